//! One camera of a daemon and the files of its stream.

use crate::durable::StateDir;
use std::path::{Path, PathBuf};
use vo_io::geometry::Axes;
use vo_io::poses::PoseFormat;

#[derive(Clone, Debug)]
pub struct Camera {
    /// `default` for `--camera-dir`, else the `NAME` of `--camera NAME=DIR`.
    pub name: String,
    pub dir: PathBuf,
    /// The trajectory (KITTI or TUM rows, appended and fsynced per pose).
    pub out: PathBuf,
    /// The event log (one JSON line per frame).
    pub events: PathBuf,
    pub format: PoseFormat,
    /// The axes rows are written in (`--frame`); the stream itself is in camera axes.
    pub axes: Axes,
    /// The folder may appear after the start (`--camera NAME=DIR`): until then it is empty.
    pub may_appear: bool,
    pub state: StateDir,
    /// A ROS 2 image topic whose images are spooled into `dir` (`--camera NAME=ros2:/topic`).
    pub topic: Option<Topic>,
}

/// A ROS 2 image topic as a camera.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topic {
    pub name: String,
    /// `sensor_msgs/msg/CompressedImage` (png, jpeg) rather than `Image`.
    pub compressed: bool,
}

impl Topic {
    /// `ros2:/topic` (`…/compressed` is a compressed one) or `ros2-compressed:/topic`.
    pub fn parse(s: &str) -> Option<Topic> {
        if let Some(t) = s.strip_prefix("ros2-compressed:") {
            return Some(Topic {
                name: t.to_owned(),
                compressed: true,
            });
        }
        let t = s.strip_prefix("ros2:")?;
        Some(Topic {
            name: t.to_owned(),
            compressed: t.ends_with("/compressed"),
        })
    }
}

impl Camera {
    /// A camera writing `out`, its event log beside it unless given.
    pub fn new(name: &str, dir: &Path, out: &Path, events: Option<&Path>, format: PoseFormat) -> Self {
        Self {
            name: name.to_owned(),
            dir: dir.to_owned(),
            out: out.to_owned(),
            events: events.map_or_else(|| out.with_extension("events.jsonl"), Path::to_owned),
            format,
            axes: Axes::Camera,
            may_appear: false,
            state: StateDir::of_output(out),
            topic: None,
        }
    }

    /// The same camera, its folder allowed to appear later.
    pub fn appearing(mut self) -> Self {
        self.may_appear = true;
        self
    }

    /// The camera folder as recorded in the stream's identity: resolved, or absolute while it
    /// does not exist yet.
    pub fn dir_identity(&self) -> std::io::Result<std::path::PathBuf> {
        if self.may_appear {
            resolved_or_absolute(&self.dir)
        } else {
            std::fs::canonicalize(&self.dir)
        }
    }

    /// A camera fed by `topic`, its images spooled into `spool`.
    pub fn from_topic(mut self, topic: Topic, spool: &Path) -> Self {
        self.dir = spool.to_owned();
        self.topic = Some(topic);
        self.may_appear = true;
        self
    }

    /// The same camera writing its rows in `axes`.
    pub fn with_axes(mut self, axes: Axes) -> Self {
        self.axes = axes;
        self
    }

    /// Refuses outputs that would collide with the stream's own files.
    pub fn check(&self) -> Result<(), String> {
        if self.out.extension().is_some_and(|e| e == "state") {
            return Err(format!(
                "--out {}: the .state extension is the name of the stream's state folder; choose another",
                self.out.display()
            ));
        }
        if self.events == self.out {
            return Err(format!(
                "the event log and the trajectory are both {}",
                self.out.display()
            ));
        }
        if self.out.is_dir() {
            return Err(format!("--out {} is a directory", self.out.display()));
        }
        match std::fs::metadata(&self.dir) {
            Ok(m) if m.is_dir() => Ok(()),
            Err(e) if self.may_appear && e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Ok(_) => Err(format!("camera directory {} is not a directory", self.dir.display())),
            Err(e) => Err(format!("camera directory {}: {e}", self.dir.display())),
        }
    }
}

/// `dir` resolved (links followed), or made absolute while it does not exist yet.
pub fn resolved_or_absolute(dir: &Path) -> std::io::Result<PathBuf> {
    match std::fs::canonicalize(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => std::path::absolute(dir),
        r => r,
    }
}

/// Open files a camera needs in the daemon and its stages (trajectory, event log, journal,
/// lock, state files, the folder being listed), with room to spare.
const FILES_PER_CAMERA: u64 = 8;
/// Open files the daemon and a stage need apart from their cameras (iceoryx2, the model).
const FILES_BESIDE: u64 = 128;

/// Refuses more cameras than the contract carries or than the open-file limit allows (which
/// is raised to its hard limit first, as far as needed).
pub fn check_count(n: usize) -> Result<(), String> {
    if n > crate::contract::MAX_CAMERAS {
        return Err(format!(
            "{n} cameras: one daemon serves at most {} (run several daemons)",
            crate::contract::MAX_CAMERAS
        ));
    }
    let need = FILES_BESIDE + FILES_PER_CAMERA * n as u64;
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit on a struct we own.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 || lim.rlim_cur >= need {
            return Ok(());
        }
        if lim.rlim_max >= need {
            lim.rlim_cur = need;
            if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) == 0 {
                return Ok(());
            }
        }
    }
    Err(format!(
        "{n} cameras need about {need} open files, but the limit is {} (hard {}): raise it (ulimit -n) or run fewer cameras per daemon",
        lim.rlim_cur, lim.rlim_max
    ))
}
