//! One generation of stage processes: their command lines, their start, and their stop.

use super::{Ended, Supervisor};
use crate::contract::{Link, Names, PoseMsg, Stage};
use crate::link::{Input, Service};
use crate::process::builtin_stage_exe;
use crate::resume::Resumed;
use crate::sink::CameraSink;
use crate::stage_cli::{CnnArgs, DecodeArgs, LstmArgs, StageArgs, StageCli};
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::process::Child;
use std::time::{Duration, Instant};

/// How long a stage that is still starting may take to end on SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// A stage process ended before the end of the stream (or never became ready).
#[derive(Debug, thiserror::Error)]
#[error("stage {stage} (pid {pid}) {what}")]
pub struct StageDied {
    pub stage: Stage,
    pub pid: u32,
    pub what: String,
    /// Whether it had connected its output (a crash) or not (a failed start).
    pub ready: bool,
}

/// The daemon's views of the two stage outputs it does not subscribe to.
pub(super) struct Probes {
    pub frames: Service<f32>,
    pub features: Service<f32>,
}

pub(super) struct Running {
    pub stage: Stage,
    pub child: Child,
    pub spawned: Instant,
    /// Its output link has a publisher: loaded, connected, past creating its iceoryx2 node.
    pub ready: bool,
}

impl Supervisor<'_> {
    /// The stage command lines of generation `id`, downstream first (each connects to the
    /// one after it).
    fn stage_lines(&self, id: &str, stop: PathBuf) -> Vec<(Stage, PathBuf, StageCli)> {
        let o = self.opt;
        let states: Vec<PathBuf> = o.cameras.iter().map(|c| c.state.path.clone()).collect();
        let line = |stage| StageCli {
            id: id.to_owned(),
            ipc_root: self.ipc.root.clone(),
            stage,
        };
        let exe = |stage: Stage| -> PathBuf {
            self.impls
                .external(stage)
                .map_or_else(|| builtin_stage_exe().unwrap_or_default(), |p| p.to_owned())
        };
        let lstm = LstmArgs {
            model: o.model.clone(),
            threads: o.lstm_threads,
            implementation: self.impls.lstm.builtin().copied(),
            state_dirs: states.clone(),
            max_batch: o.max_batch,
        };
        let cnn = CnnArgs {
            model: o.model.clone(),
            threads: o.cnn_threads,
            implementation: self.impls.cnn.builtin().copied(),
        };
        let decode = DecodeArgs {
            camera_dirs: o.cameras.iter().map(|c| c.dir.clone()).collect(),
            state_dirs: states,
            model: o.model.clone(),
            sequence: std::process::id() as u64,
            settle_ms: o.settle_ms,
            retry_ms: o.retry_ms,
            exit_after_idle_ms: o.exit_after_idle.map(|d| d.as_millis() as u64),
            stop_file: Some(stop),
        };
        vec![
            (Stage::Lstm, exe(Stage::Lstm), line(StageArgs::Lstm(lstm))),
            (Stage::Cnn, exe(Stage::Cnn), line(StageArgs::Cnn(cnn))),
            (Stage::Decode, exe(Stage::Decode), line(StageArgs::Decode(decode))),
        ]
    }

    /// Checks again that every executable may run: one that may not any more fails its swap
    /// (the previous implementation goes on); the daemon's first choice failing is fatal.
    fn recheck(&mut self) -> Result<()> {
        for stage in Stage::ALL {
            if let Err(why) = self.impls.recheck_stage(stage)
                && !self.fail_swap(stage, &why)
            {
                bail!("the {stage} stage may not run any more: {why}");
            }
        }
        Ok(())
    }

    /// Starts every stage; on a failed start the ones started are stopped.
    fn spawn(&self, id: &str) -> Result<Vec<Running>, StageDied> {
        let mut stages = Vec::new();
        for (stage, exe, cli) in self.stage_lines(id, self.dir.stop_file()) {
            match crate::process::spawn_stage(&exe, &cli) {
                Ok(child) => stages.push(Running {
                    stage,
                    child,
                    spawned: Instant::now(),
                    ready: false,
                }),
                Err(e) => {
                    stop_all(&mut stages);
                    return Err(StageDied {
                        stage,
                        pid: 0,
                        what: format!("could not start: {e:#}"),
                        ready: false,
                    });
                }
            }
        }
        Ok(stages)
    }

    /// One generation of stage processes, from the durable output to the end of the stream.
    pub(super) fn generation(&mut self, generation: u32) -> Result<Ended> {
        let id = format!("{}-{generation}", std::process::id());
        let names = Names::new(&id);
        let node = self.ipc.node(&format!("daemon-{id}"), false)?;
        let mut poses = Input::<PoseMsg>::open(&node, &names, Link::Poses)?;
        let probes = Probes {
            frames: crate::link::service::<f32>(&node, &names, Link::Frames)?,
            features: crate::link::service::<f32>(&node, &names, Link::Features)?,
        };
        let mut sinks = Vec::new();
        for (i, cam) in self.opt.cameras.iter().enumerate() {
            let r: Resumed = crate::resume::prepare(cam, &self.config)?;
            let ros2 = self.ros2.clone().map(|r| (r, i));
            sinks.push(CameraSink::open(
                cam,
                &r,
                self.metrics.clone(),
                self.view.clone(),
                ros2,
            )?);
        }
        let _ = std::fs::remove_file(self.dir.stop_file());
        self.recheck()?;
        let mut stages = match self.spawn(&id) {
            Ok(s) => s,
            Err(died) => return Ok(Ended::Died(died)),
        };
        tracing::info!(
            "vo-daemon {id}: decode={} cnn={} lstm={}, {} camera(s), model {}",
            self.impls.decode,
            self.impls.cnn,
            self.impls.lstm,
            self.opt.cameras.len(),
            self.opt.model.display()
        );
        let res = self.pump(&mut poses, &probes, &mut sinks, &mut stages);
        // Our subscriber going away is what lets the stages, lingering on their last samples, exit.
        drop(poses);
        let clean = matches!(res, Ok(Ended::Stream { .. } | Ended::Swap(_)));
        if !clean {
            stop_all(&mut stages);
        }
        for s in &mut stages {
            let st = s.child.wait()?;
            if clean && !st.success() {
                bail!("stage {} exited with {st}", s.stage);
            }
        }
        if !clean {
            // Free what the killed stages held in shared memory.
            let _ = node.try_cleanup_dead_nodes();
        }
        res
    }
}

/// Stops a generation that cannot go on (a stage died, a forced exit). A ready stage is past
/// making its iceoryx2 ports, so it is killed at once, as if it had crashed: what it had in
/// flight is replayed, and waiting for it to drain into a dead neighbour would only stall the
/// restart. A stage still starting gets SIGTERM (which a built-in stage defers while it makes
/// a node or port, so what it leaves is cleanable) and [`STOP_GRACE`] to go.
pub(super) fn stop_all(stages: &mut [Running]) {
    for s in stages.iter() {
        let sig = if s.ready { libc::SIGKILL } else { libc::SIGTERM };
        // SAFETY: a signal to a child we have not yet waited for (its pid is still ours).
        unsafe {
            libc::kill(s.child.id() as libc::pid_t, sig);
        }
    }
    let start = Instant::now();
    while start.elapsed() < STOP_GRACE && stages.iter_mut().any(|s| matches!(s.child.try_wait(), Ok(None))) {
        std::thread::sleep(Duration::from_millis(5));
    }
    for s in stages {
        let _ = s.child.kill();
    }
}
