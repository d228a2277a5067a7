//! The status file (`vo-daemon status`) and the backlog it reports.

use super::Supervisor;
use super::generation::Running;
use crate::camera::Camera;
use crate::contract::{Stage, now_ns};
use crate::process::proc_state;
use crate::records::{CameraStatus, StageStatus, Status};
use crate::sink::{CameraSink, Recent};
use std::time::Duration;

/// The pipeline counts as stalled after this long without a pose while files wait.
const STALL: Duration = Duration::from_secs(10);

impl Supervisor<'_> {
    fn camera_status(&self, s: &CameraSink) -> CameraStatus {
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let files = vo_io::dataset::count_images(&s.cam.dir).map_or(0, |n| n as u64);
        let lag = files.saturating_sub(s.poses + s.errors);
        let stalled = s.last_pose.map_or(self.started.elapsed(), |t| t.elapsed());
        CameraStatus {
            name: s.cam.name.clone(),
            camera_dir: s.cam.dir.display().to_string(),
            out: s.out_abs.clone(),
            frames_written: s.poses,
            errors: s.errors,
            frames_per_s: s.latency.count as f64 / elapsed,
            files_in_camera_dir: files,
            lag_files: lag,
            latency_ms_p50: s.latency.percentile(0.5),
            latency_ms_p99: s.latency.percentile(0.99),
            stalled_s: if lag > 0 && stalled > STALL {
                stalled.as_secs_f64()
            } else {
                0.0
            },
        }
    }

    fn stage_status(&self, stage: Stage, sinks: &[CameraSink], stages: &[Running]) -> StageStatus {
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let run = stages.iter().find(|s| s.stage == stage);
        let pid = run.map_or(0, |s| s.child.id());
        let mut all = Recent::default();
        for s in sinks {
            let r = &s.stage_ms[stage.index()];
            all.values.extend(r.values.iter().copied());
            all.count += r.count;
        }
        StageStatus {
            stage,
            pid,
            implementation: self.impls.name(stage),
            state: match run {
                Some(r) if !r.ready && proc_state(pid) == "running" => "starting".into(),
                _ => proc_state(pid).into(),
            },
            frames_per_s: all.count as f64 / elapsed,
            latency_ms_p50: all.percentile(0.5),
            latency_ms_p99: all.percentile(0.99),
        }
    }

    fn status(&self, sinks: &[CameraSink], stages: &[Running]) -> Status {
        Status {
            pid: std::process::id(),
            running: true,
            cameras: sinks.iter().map(|s| self.camera_status(s)).collect(),
            stages: Stage::ALL
                .iter()
                .map(|&stage| self.stage_status(stage, sinks, stages))
                .collect(),
            restarts: self.restarts.len() as u32,
            swaps: self.swaps.clone(),
            updated_unix_s: now_ns() as f64 * 1e-9,
        }
    }

    pub(super) fn write_status(&self, sinks: &[CameraSink], stages: &[Running]) {
        let st = self.status(sinks, stages);
        for c in &st.cameras {
            self.metrics.backlog(&c.name, c.lag_files);
        }
        if let Err(e) = self.dir.write_status(&st) {
            tracing::warn!("cannot write the status file: {e:#}");
        }
    }

    /// The status after the daemon's last generation: not running.
    pub(super) fn final_status(&self) {
        if let Ok(Some(mut st)) = self.dir.read_status() {
            st.running = false;
            st.swaps = self.swaps.clone();
            st.updated_unix_s = now_ns() as f64 * 1e-9;
            let _ = self.dir.write_status(&st);
        }
    }
}

/// Image files of `cam` named after the last name its stream has done (none done: all).
pub(super) fn leftover(cam: &Camera) -> usize {
    let done = crate::durable::last_entry(&cam.state.journal()).map(|e| e.done_through().to_owned());
    std::fs::read_dir(&cam.dir)
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str().map(str::to_owned))
                .filter(|n| vo_io::dataset::is_image_name(n))
                .filter(|n| {
                    done.as_deref()
                        .is_none_or(|l| vo_io::dataset::natural_cmp(n, l).is_gt())
                })
                .count()
        })
        .unwrap_or(0)
}
