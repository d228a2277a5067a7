//! The sink loop of a generation: poses to the sinks, swap requests and signals to a drain,
//! and the watch over the stage processes.

use super::generation::{Probes, Running, StageDied, stop_all};
use super::{Ended, PendingSwap, Supervisor};
use crate::contract::{FrameHeader, Kind, PoseMsg, Stage};
use crate::link::{Input, publishers};
use crate::process::signals;
use crate::sink::CameraSink;
use anyhow::{Context, Result, anyhow, bail};
use std::time::{Duration, Instant};

impl Supervisor<'_> {
    /// Runs until the end of the stream reaches the sink, or a stage dies.
    pub(super) fn pump(
        &mut self,
        poses: &mut Input<PoseMsg>,
        probes: &Probes,
        sinks: &mut [CameraSink],
        stages: &mut [Running],
    ) -> Result<Ended> {
        let mut swaps = Vec::new();
        let mut drain = false;
        let mut last_status = Instant::now() - Duration::from_secs(10);
        loop {
            if let Some(sample) = poses.next(Duration::from_millis(50))? {
                let hdr: FrameHeader = *sample.user_header();
                let sink = sinks
                    .get_mut(hdr.camera as usize)
                    .ok_or_else(|| anyhow!("pose of camera {} (there are {})", hdr.camera, self.opt.cameras.len()))?;
                match hdr.kind() {
                    Some(Kind::Data) => {
                        let msg = *sample.payload().first().ok_or_else(|| anyhow!("empty pose sample"))?;
                        drop(sample);
                        sink.pose(&hdr, &msg)?;
                    }
                    Some(Kind::Error) => {
                        drop(sample);
                        sink.error(&hdr)?;
                    }
                    Some(Kind::End) => {
                        drop(sample);
                        return self.stream_end(sinks, stages, drain, hdr.backlog, swaps);
                    }
                    Some(Kind::Context) | None => bail!("unexpected sample kind {}", hdr.kind),
                }
            }
            drain |= self.drain_asked(&mut swaps, drain, stages)?;
            // A drain needs every stage: one still starting (it may never) has let nothing
            // through, so a signal then stops the generation at once.
            if signals() > 0 && stages.iter().any(|s| !s.ready) {
                return Ok(Ended::Stopped);
            }
            if drain && !self.dir.stop_file().exists() {
                std::fs::write(self.dir.stop_file(), b"").context("cannot ask decode to stop")?;
            }
            if let Some(died) = self.watch_stages(poses, probes, stages)? {
                return Ok(Ended::Died(died));
            }
            if last_status.elapsed() >= Duration::from_secs(1) {
                last_status = Instant::now();
                self.write_status(sinks, stages);
            }
        }
    }

    fn stream_end(
        &mut self,
        sinks: &mut [CameraSink],
        stages: &[Running],
        drained: bool,
        left: u32,
        swaps: Vec<PendingSwap>,
    ) -> Result<Ended> {
        for s in sinks.iter_mut() {
            s.sync()?;
        }
        self.write_status(sinks, stages);
        Ok(if swaps.is_empty() {
            Ended::Stream { drained, left }
        } else {
            Ended::Swap(swaps)
        })
    }

    /// Whether a swap request or a first signal asks for a drain now; a second signal forces.
    fn drain_asked(&mut self, swaps: &mut Vec<PendingSwap>, draining: bool, stages: &mut [Running]) -> Result<bool> {
        if !draining && self.take_swaps(swaps) {
            tracing::info!("swap requested: draining to a frame boundary");
            return Ok(true);
        }
        match signals() {
            0 => Ok(false),
            1 => {
                if !draining {
                    tracing::info!("termination requested: draining (a second signal forces the exit)");
                }
                Ok(true)
            }
            _ => {
                stop_all(stages);
                bail!("second termination signal: stages killed, frames in flight not written");
            }
        }
    }

    /// Notices stages that became ready (confirming swaps), that ended early, or that did not
    /// become ready within the start timeout (killed, then reported as a failed start).
    fn watch_stages(
        &mut self,
        poses: &Input<PoseMsg>,
        probes: &Probes,
        stages: &mut [Running],
    ) -> Result<Option<StageDied>> {
        for s in stages.iter_mut() {
            if !s.ready {
                s.ready = match s.stage {
                    Stage::Decode => publishers(&probes.frames) > 0,
                    Stage::Cnn => publishers(&probes.features) > 0,
                    Stage::Lstm => publishers(&poses.service) > 0,
                };
                if s.ready {
                    self.confirm(s.stage);
                }
            }
            if let Some(st) = s.child.try_wait()? {
                if st.success() && s.stage == Stage::Decode {
                    continue; // decode ends after sending the end of the stream
                }
                return Ok(Some(StageDied {
                    stage: s.stage,
                    pid: s.child.id(),
                    what: if st.success() {
                        "ended before the end of the stream".into()
                    } else {
                        format!("died: {st}")
                    },
                    ready: s.ready,
                }));
            }
            if !s.ready && s.spawned.elapsed() > self.opt.start_timeout {
                return Ok(Some(StageDied {
                    stage: s.stage,
                    pid: s.child.id(),
                    what: format!("did not connect within {:?} of its start", self.opt.start_timeout),
                    ready: false,
                }));
            }
        }
        Ok(None)
    }
}
