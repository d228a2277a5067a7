//! The sink of one camera: each frame's event line, then its journal entry with its pose row
//! (fsynced, with the event log's length), then the row appended to the trajectory and
//! fsynced. Whatever a kill -9 interrupts, a restart finds each frame's row and event exactly
//! once, completes a journaled row the trajectory lacks, or redoes the frame; and a row is in
//! the trajectory only once it is durable, so a camera that deletes a frame when its pose
//! appears (a ring buffer) never loses it. Errors get an event line and a journal entry.

use crate::camera::Camera;
use crate::contract::{ErrorKind, FrameHeader, PoseMsg, Stage, now_ns};
use crate::durable::JournalEntry;
use crate::metrics::Metrics;
use crate::records::{Event, EventRecord, PoseEvent};
use crate::resume::Resumed;
use anyhow::{Context, Result};
use std::fs::File;
use std::io::Write;
use std::sync::Arc;
use vo_io::Se3;
use vo_io::poses::{PoseFormat, TumPose, format_kitti_row, format_tum_row};

/// The last [`Recent::KEEP`] values of a timing and how many there were in all: status
/// percentiles are over recent frames, and a daemon that runs for days keeps flat memory.
#[derive(Default, Clone)]
pub struct Recent {
    pub values: std::collections::VecDeque<f64>,
    pub count: u64,
}

impl Recent {
    const KEEP: usize = 200;

    pub fn push(&mut self, v: f64) {
        if self.values.len() == Self::KEEP {
            self.values.pop_front();
        }
        self.values.push_back(v);
        self.count += 1;
    }

    pub fn percentile(&self, q: f64) -> f64 {
        if self.values.is_empty() {
            return 0.0;
        }
        let mut s: Vec<f64> = self.values.iter().copied().collect();
        s.sort_by(f64::total_cmp);
        s[((s.len() - 1) as f64 * q).round() as usize]
    }
}

/// Entries after which the journal is rewritten with its last one (it needs no history).
const COMPACT_EVERY: u64 = 10_000;

pub struct CameraSink {
    pub cam: Camera,
    traj: File,
    events: File,
    /// Bytes in the event log.
    events_len: u64,
    journal: File,
    journal_entries: u64,
    pub poses: u64,
    pub errors: u64,
    context: Option<u64>,
    /// The name done so far that sorts last ([`JournalEntry::done_through`]).
    done_through: Option<String>,
    /// Arrival → pose written (ms).
    pub latency: Recent,
    /// Per stage processing time (ms).
    pub stage_ms: [Recent; 3],
    pub last_pose: Option<std::time::Instant>,
    metrics: Arc<Metrics>,
    view: Option<Arc<vo_view::Viewer>>,
    /// The trajectory's absolute path, as the status file names it (so `--out` from any
    /// folder finds this daemon, and only it).
    pub out_abs: String,
    /// The ROS 2 publishers and this camera's index among them.
    ros2: Option<(Arc<crate::ros2::Ros2Out>, usize)>,
    /// The view failed once (reported once; the trajectory never waits for it).
    view_failed: bool,
}

fn with_file<T>(path: &std::path::Path, r: std::io::Result<T>) -> Result<T> {
    r.with_context(|| format!("cannot write {}", path.display()))
}

impl CameraSink {
    pub fn open(
        cam: &Camera,
        resumed: &Resumed,
        metrics: Arc<Metrics>,
        view: Option<Arc<vo_view::Viewer>>,
        ros2: Option<(Arc<crate::ros2::Ros2Out>, usize)>,
    ) -> Result<Self> {
        let open = |p: &std::path::Path| {
            crate::runtime::open_append(p).with_context(|| format!("cannot open {}", p.display()))
        };
        let mut traj = open(&cam.out)?;
        if cam.format == PoseFormat::Tum && traj.metadata()?.len() == 0 {
            with_file(&cam.out, writeln!(traj, "# timestamp tx ty tz qx qy qz qw"))?;
        }
        let events = open(&cam.events)?;
        Ok(Self {
            traj,
            events_len: events.metadata()?.len(),
            events,
            journal: open(&cam.state.journal())?,
            journal_entries: 1,
            poses: resumed.poses,
            errors: resumed.errors,
            context: resumed.context,
            done_through: resumed.point.after.clone(),
            latency: Recent::default(),
            stage_ms: Default::default(),
            last_pose: None,
            metrics,
            view,
            ros2,
            out_abs: crate::control::absolute(&cam.out)
                .unwrap_or_else(|_| cam.out.clone())
                .display()
                .to_string(),
            view_failed: false,
            cam: cam.clone(),
        })
    }

    fn journal(&mut self, hdr: &FrameHeader, posed: bool, row: Option<String>) -> Result<()> {
        let name = hdr.name();
        if self
            .done_through
            .as_deref()
            .is_none_or(|d| vo_io::dataset::natural_cmp(&name, d).is_gt())
        {
            self.done_through = Some(name);
        }
        let e = JournalEntry {
            frame: hdr.frame,
            file: hdr.name(),
            posed,
            poses: self.poses,
            errors: self.errors,
            context: self.context,
            events_end: Some(self.events_len),
            row,
            done_through: self.done_through.clone(),
            at_ns: Some(now_ns()),
        };
        let path = self.cam.state.journal();
        with_file(&path, writeln!(self.journal, "{}", serde_json::to_string(&e)?))?;
        with_file(&path, self.journal.sync_data())?;
        self.journal_entries += 1;
        if self.journal_entries >= COMPACT_EVERY {
            crate::runtime::write_atomic(&path, (serde_json::to_string(&e)? + "\n").as_bytes())?;
            self.journal = crate::runtime::open_append(&path)?;
            self.journal_entries = 1;
        }
        Ok(())
    }

    fn event(&mut self, rec: &EventRecord) -> Result<()> {
        let line = serde_json::to_string(rec)? + "\n";
        with_file(&self.cam.events, self.events.write_all(line.as_bytes()))?;
        self.events_len += line.len() as u64;
        Ok(())
    }

    /// Writes one pose: its event, its journal entry (with the row), its row.
    pub fn pose(&mut self, hdr: &FrameHeader, msg: &PoseMsg) -> Result<()> {
        let camera_pose = Se3::from_kitti_row(&msg.absolute);
        let pose = self.cam.axes.from_camera(&camera_pose);
        let row = match self.cam.format {
            PoseFormat::Kitti => format_kitti_row(&pose),
            PoseFormat::Tum => format_tum_row(&TumPose::from_se3(hdr.capture_ns as f64 * 1e-9, &pose)),
        };
        self.poses += 1;
        let written = now_ns();
        let ms = |s: Stage| hdr.stage_ns[s.index()] as f64 * 1e-6;
        let p = PoseEvent {
            decode_ms: ms(Stage::Decode),
            cnn_ms: ms(Stage::Cnn),
            lstm_ms: ms(Stage::Lstm),
            lstm_batch: hdr.batch,
            latency_ms: written.saturating_sub(hdr.arrival_ns) as f64 * 1e-6,
            written_ns: written,
            decode_impl: hdr.producer(Stage::Decode),
            cnn_impl: hdr.producer(Stage::Cnn),
            lstm_impl: hdr.producer(Stage::Lstm),
        };
        self.latency.push(p.latency_ms);
        for s in Stage::ALL {
            self.stage_ms[s.index()].push(ms(s));
        }
        self.last_pose = Some(std::time::Instant::now());
        self.metrics.pose(&self.cam.name, &p);
        let times = [
            ("decode", p.decode_ms),
            ("cnn", p.cnn_ms),
            ("lstm", p.lstm_ms),
            ("latency", p.latency_ms),
        ];
        self.event(&EventRecord {
            camera: self.cam.name.clone(),
            frame: hdr.frame,
            file: hdr.name(),
            what: Event::Pose(p),
        })?;
        let previous = self.context.replace(hdr.frame);
        self.journal(hdr, true, Some(row.clone()))?;
        with_file(&self.cam.out, writeln!(self.traj, "{row}"))?;
        with_file(&self.cam.out, self.traj.sync_data())?;
        // Only the newest context is ever needed again.
        if let Some(p) = previous.filter(|p| *p != hdr.frame) {
            let _ = std::fs::remove_file(self.cam.state.frame_copy(p));
            let _ = std::fs::remove_file(self.cam.state.lstm_snapshot(p));
        }
        if let Some((r, i)) = &self.ros2 {
            r.publish(*i, hdr.capture_ns, &camera_pose, &self.cam.dir.join(hdr.name()));
        }
        self.unspool(hdr);
        self.view(hdr, &camera_pose, &times);
        Ok(())
    }

    /// The pose, the frame and its timings in rerun, after the row is durable.
    fn view(&mut self, hdr: &FrameHeader, pose: &Se3, times: &[(&str, f64)]) {
        let Some(v) = &self.view else { return };
        let at = vo_view::At {
            frame: hdr.frame,
            capture_ns: Some(hdr.capture_ns),
        };
        let name = &self.cam.name;
        let logged = v.pose(name, at, pose).and_then(|()| {
            v.frame(name, at, &self.cam.dir.join(hdr.name()));
            times.iter().try_for_each(|(what, ms)| v.timing(name, at, what, *ms))
        });
        if let Err(e) = logged
            && !std::mem::replace(&mut self.view_failed, true)
        {
            tracing::warn!("{name}: rerun view: {e} (poses go on being written; reported once)");
        }
    }

    /// A topic camera's spooled file, once its frame is done (decode kept what a restart needs).
    fn unspool(&self, hdr: &FrameHeader) {
        if self.cam.topic.is_some() {
            let _ = std::fs::remove_file(self.cam.dir.join(hdr.name()));
        }
    }

    /// Records a file that could not be used.
    pub fn error(&mut self, hdr: &FrameHeader) -> Result<()> {
        tracing::warn!(
            "{} frame {} ({}): {}",
            self.cam.name,
            hdr.frame,
            hdr.name(),
            hdr.error()
        );
        self.errors += 1;
        let kind = hdr.error_kind().map_or("unknown", ErrorKind::name);
        self.metrics.error(&self.cam.name, kind);
        self.event(&EventRecord {
            camera: self.cam.name.clone(),
            frame: hdr.frame,
            file: hdr.name(),
            what: Event::Error {
                error: hdr.error(),
                kind: kind.to_owned(),
            },
        })?;
        self.journal(hdr, false, None)?;
        self.unspool(hdr);
        Ok(())
    }

    pub fn sync(&mut self) -> Result<()> {
        with_file(&self.cam.events, self.events.flush())?;
        with_file(&self.cam.out, self.traj.sync_all())
    }
}
