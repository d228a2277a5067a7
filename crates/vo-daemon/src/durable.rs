//! What survives a crash, per camera stream: the trajectory the user keeps, and beside it a
//! state folder (`<out>.state/`) the daemon owns.
//!
//! | file in the state folder | written by | holds |
//! | --- | --- | --- |
//! | `lock` | daemon | an exclusive lock: one daemon per output (its pid inside) |
//! | `stream.json` | daemon | the stream's identity: camera folder, model fingerprint, frame size, format |
//! | `journal.jsonl` | sink | one [`JournalEntry`] per frame, after its pose row (fsynced) |
//! | `resume.json` | daemon, before each start | the [`ResumePoint`] the stages continue from |
//! | `frames/<frame>` | decode | the bytes of each decoded file, so a restart can pair the next frame with the last one posed even when the camera deleted it |
//! | `lstm/<frame>.json` | LSTM stage | an [`LstmSnapshot`]: the state after that frame |
//!
//! The sink removes copies and snapshots older than the last frame posed, so the folder holds
//! only the frames in flight.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vo_io::Se3;
use vo_lstm::LstmState;

/// The state folder of one output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StateDir {
    pub path: PathBuf,
}

impl StateDir {
    /// `traj.txt` → `traj.state/`.
    pub fn of_output(out: &Path) -> Self {
        Self {
            path: out.with_extension("state"),
        }
    }

    pub fn lock(&self) -> PathBuf {
        self.path.join("lock")
    }

    pub fn identity(&self) -> PathBuf {
        self.path.join("stream.json")
    }

    pub fn journal(&self) -> PathBuf {
        self.path.join("journal.jsonl")
    }

    pub fn resume(&self) -> PathBuf {
        self.path.join("resume.json")
    }

    pub fn frames(&self) -> PathBuf {
        self.path.join("frames")
    }

    /// The copy of frame `frame`'s file.
    pub fn frame_copy(&self, frame: u64) -> PathBuf {
        self.frames().join(format!("{frame:012}"))
    }

    pub fn lstm(&self) -> PathBuf {
        self.path.join("lstm")
    }

    pub fn lstm_snapshot(&self, frame: u64) -> PathBuf {
        self.lstm().join(format!("{frame:012}.json"))
    }

    /// Frame numbers of the files in `dir` named `<frame>[.json]`.
    pub fn numbered(dir: &Path) -> Vec<u64> {
        std::fs::read_dir(dir)
            .map(|r| {
                r.flatten()
                    .filter_map(|e| {
                        let n = e.file_name();
                        let s = n.to_str()?;
                        s.strip_suffix(".json").unwrap_or(s).parse().ok()
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// One frame done: posed (a row in the trajectory) or reported (a file that could not be read).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct JournalEntry {
    pub frame: u64,
    pub file: String,
    pub posed: bool,
    /// Pose rows in the trajectory after this frame.
    pub poses: u64,
    /// Files reported as bad so far.
    pub errors: u64,
    /// The last frame posed so far (the next pair's first frame).
    pub context: Option<u64>,
    /// Bytes of the event log once this frame's event is in it: a restart cuts what a killed
    /// daemon wrote past it (the event of a frame the journal does not have, to be redone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events_end: Option<u64>,
    /// This frame's pose row, durable before it is appended to the trajectory: a row a camera
    /// has seen (and deleted its frame for) is never dropped by a restart, only completed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row: Option<String>,
    /// The name done so far that sorts last (natural order): files named up to it are done.
    /// Not always `file`: a file refused for arriving late sorts before frames already posed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub done_through: Option<String>,
    /// When this entry was written (ns since the Unix epoch): a file named before
    /// `done_through` but modified after this arrived while no daemon ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_ns: Option<u64>,
}

impl JournalEntry {
    /// Files named up to this one (natural order) are done.
    pub fn done_through(&self) -> &str {
        self.done_through.as_deref().unwrap_or(&self.file)
    }
}

/// The last entry of a journal, if it has one that parses.
pub fn last_entry(journal: &Path) -> Option<JournalEntry> {
    let text = std::fs::read_to_string(journal).ok()?;
    serde_json::from_str(text.lines().rev().find(|l| !l.trim().is_empty())?).ok()
}

/// Where a (re)started stream continues.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResumePoint {
    /// Index of the next frame.
    pub next_frame: u64,
    /// The last file done; files named before it (natural order) are done.
    pub after: Option<String>,
    /// The last frame posed: its copy primes the CNN's pairing, its LSTM snapshot the state.
    /// `None` starts a fresh pairing (a stream whose saved context could not be used).
    pub context: Option<u64>,
    /// The LSTM continues from a zero state at this pose (its snapshot was damaged).
    #[serde(default)]
    pub fresh_lstm_at: Option<[u64; 12]>,
    /// When the last run's last frame was done (see [`JournalEntry::at_ns`]).
    #[serde(default)]
    pub done_at_ns: Option<u64>,
}

/// The LSTM stage's state after one frame, and the pose it integrated to. Float bits
/// throughout, so a resumed stream continues to the bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LstmSnapshot {
    pub frame: u64,
    pub state: LstmState,
    pub pose: [u64; 12],
}

impl LstmSnapshot {
    pub fn new(frame: u64, state: &LstmState, pose: &Se3) -> Self {
        Self {
            frame,
            state: state.clone(),
            pose: pose.to_kitti_row().map(f64::to_bits),
        }
    }

    pub fn pose(&self) -> Se3 {
        Se3::from_kitti_row(&self.pose.map(f64::from_bits))
    }
}

/// The identity of a stream: a resume with another camera, model, size or format is refused.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamIdentity {
    /// The camera folder, canonical, as bytes (any path, UTF-8 or not).
    pub camera_dir: Vec<u8>,
    /// `vo_io::digest::fingerprint` of config.json and model.safetensors.
    pub model: String,
    pub width: usize,
    pub height: usize,
    pub format: String,
}

impl StreamIdentity {
    /// The first field that differs, as `what: was → now`.
    pub fn mismatch(&self, now: &StreamIdentity) -> Option<String> {
        let lossy = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        if self.camera_dir != now.camera_dir {
            return Some(format!(
                "camera folder {} → {}",
                lossy(&self.camera_dir),
                lossy(&now.camera_dir)
            ));
        }
        if self.model != now.model {
            return Some(format!("model fingerprint {} → {}", self.model, now.model));
        }
        if (self.width, self.height) != (now.width, now.height) {
            return Some(format!(
                "frame size {}x{} → {}x{}",
                self.width, self.height, now.width, now.height
            ));
        }
        if self.format != now.format {
            return Some(format!("pose format {} → {}", self.format, now.format));
        }
        None
    }
}
