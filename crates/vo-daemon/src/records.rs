//! The records the daemon writes for people and tools, each a serde type that the writer and
//! every reader share: the event log (one JSON line per frame) and the status file.

use crate::contract::Stage;
use serde::{Deserialize, Serialize};

/// One line of the event log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// The camera's name (`default` with `--camera-dir`).
    pub camera: String,
    pub frame: u64,
    pub file: String,
    #[serde(flatten)]
    pub what: Event,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Event {
    Pose(PoseEvent),
    /// A file that could not be used; the stream went on without it.
    Error {
        error: String,
        /// `unreadable`, `out_of_order`, `skipped` or `vanished` (`contract::ErrorKind`).
        #[serde(default)]
        kind: String,
    },
}

/// A pose written: where its time went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseEvent {
    pub decode_ms: f64,
    pub cnn_ms: f64,
    pub lstm_ms: f64,
    /// Frames the LSTM computed together with this one.
    pub lstm_batch: u32,
    /// From decode seeing the complete file to the pose row written.
    pub latency_ms: f64,
    /// When the pose row was written (ns since the Unix epoch).
    pub written_ns: u64,
    /// The implementation each stage ran on this frame.
    pub decode_impl: String,
    pub cnn_impl: String,
    pub lstm_impl: String,
}

impl EventRecord {
    pub fn pose(&self) -> Option<&PoseEvent> {
        match &self.what {
            Event::Pose(p) => Some(p),
            Event::Error { .. } => None,
        }
    }
}

/// Reads an event log (tools and tests; the daemon itself never needs it to resume).
pub fn read_events(path: &std::path::Path) -> anyhow::Result<Vec<EventRecord>> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{}:{}: not an event record", path.display(), i + 1))
        })
        .collect()
}

/// `vo-daemon status`: the running (or last) daemon of one output.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub pid: u32,
    /// False once the daemon has exited (the file stays for `status`).
    pub running: bool,
    pub cameras: Vec<CameraStatus>,
    pub stages: Vec<StageStatus>,
    /// Stage restarts after a crash, swaps done, since the daemon started.
    pub restarts: u32,
    pub swaps: Vec<SwapOutcome>,
    pub updated_unix_s: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraStatus {
    pub name: String,
    pub camera_dir: String,
    pub out: String,
    /// Poses in the trajectory (over all runs of this output).
    pub frames_written: u64,
    pub errors: u64,
    pub frames_per_s: f64,
    pub files_in_camera_dir: u64,
    /// Files in the folder not written yet (the backlog).
    pub lag_files: u64,
    pub latency_ms_p50: f64,
    pub latency_ms_p99: f64,
    /// Seconds without a pose while files wait (0 while it keeps up).
    pub stalled_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageStatus {
    pub stage: Stage,
    pub pid: u32,
    /// The implementation it runs (a built-in name or an executable's path).
    pub implementation: String,
    /// `running`, `stopped` (SIGSTOP) or `stalled` (no frame out of it for a while with
    /// frames waiting).
    pub state: String,
    pub frames_per_s: f64,
    pub latency_ms_p50: f64,
    pub latency_ms_p99: f64,
}

/// The result of one `vo-daemon swap` request.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwapOutcome {
    /// The request's id (its file name), so the client can wait for its own.
    pub request: String,
    /// The stage asked for (none when the request could not be read).
    pub stage: Option<Stage>,
    pub implementation: String,
    /// `None` when the stage now runs it; else why not (and it runs the previous one).
    pub error: Option<String>,
}

/// One `vo-daemon swap` request, as the client writes it into the daemon's control folder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwapRequest {
    pub stage: Stage,
    pub implementation: String,
}
