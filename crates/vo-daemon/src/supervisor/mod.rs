//! `vo-daemon run`: owns the outputs, starts the stage processes, writes what comes out (the
//! sink), watches the children and restarts them, swaps implementations on request, and stops
//! cleanly on SIGINT/SIGTERM (a second one forces) or once decode reports the cameras idle.
//!
//! Every start of the stages — the first, after a crash, after a swap — goes through the same
//! path: [`crate::resume::prepare`] turns each stream's durable output into a resume point,
//! and the stages continue from it.
//!
//! Rooms: this file (options, the run loop), [`restart`] (what a stage's death leads to),
//! [`generation`] (one set of stage processes: spawn, stop), [`pump`] (the sink loop and
//! the watch over the children), [`swap`] (requests and [`PendingSwap`]), [`status`].

mod generation;
mod pump;
mod restart;
mod status;
mod swap;

pub use generation::StageDied;
pub use swap::PendingSwap;

use crate::camera::Camera;
use crate::control::DaemonDir;
use crate::durable::StreamIdentity;
use crate::impls::Impls;
use crate::link::Ipc;
use crate::lock::OutputLock;
use crate::metrics::Metrics;
use crate::records::SwapOutcome;
use crate::runtime::RuntimeDir;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use vo_io::model::{ModelConfig, ModelDir};

pub struct RunOptions {
    pub cameras: Vec<Camera>,
    pub model: PathBuf,
    /// Decode ends the stream once no file was complete or being written for this long.
    pub exit_after_idle: Option<Duration>,
    /// Compute threads of the CNN and of the LSTM stage.
    pub cnn_threads: usize,
    pub lstm_threads: usize,
    pub settle_ms: u64,
    pub retry_ms: u64,
    /// Most frames the LSTM stage computes in one batch (see `contract::MAX_BATCH`).
    pub max_batch: u32,
    /// Implementations to start with (`vo-daemon swap` changes them while running).
    pub impls: Impls,
    /// A stage not connected this long after its start has failed to start.
    pub start_timeout: Duration,
    /// Where to serve `/metrics`, if anywhere.
    pub metrics: Option<std::net::SocketAddr>,
    /// Where to log the rerun view, if anywhere.
    pub view: Option<vo_view::ViewTarget>,
    /// What to publish on ROS 2, if anything.
    pub ros2: crate::ros2::Ros2Options,
}

/// How a generation of stages ended.
pub enum Ended {
    /// The stream ended: a drain asked for, or decode found the cameras idle.
    Stream { drained: bool, left: u32 },
    /// Drained at a frame boundary for these swaps.
    Swap(Vec<PendingSwap>),
    /// A stage died (or never became ready); the others were stopped.
    Died(StageDied),
    /// A termination signal while a stage was still starting: nothing can be in flight
    /// then, so the stages were stopped at once rather than drained.
    Stopped,
}

struct Supervisor<'a> {
    opt: &'a RunOptions,
    config: ModelConfig,
    ipc: Ipc,
    dir: DaemonDir,
    impls: Impls,
    started: Instant,
    restarts: Vec<Instant>,
    swaps: Vec<SwapOutcome>,
    /// Swaps applied to the generation starting now, confirmed once their stage is ready.
    unconfirmed: Vec<PendingSwap>,
    metrics: Arc<Metrics>,
    view: Option<Arc<vo_view::Viewer>>,
    ros2: Option<Arc<crate::ros2::Ros2Out>>,
}

/// Runs the daemon until the stream ends; see the module doc.
pub fn run(opt: &RunOptions) -> Result<()> {
    let config = check(opt)?;
    let rt = RuntimeDir::open()?;
    for c in &opt.cameras {
        std::fs::create_dir_all(&c.state.path).with_context(|| format!("cannot create {}", c.state.path.display()))?;
        crate::trust::check_output(&c.state.path, &[&c.out, &c.events]).map_err(anyhow::Error::msg)?;
    }
    let _locks = opt
        .cameras
        .iter()
        .map(|c| OutputLock::acquire(&c.out, &c.state))
        .collect::<Result<Vec<_>, _>>()?;
    check_identities(opt, &config)?;
    let outs: Vec<PathBuf> = opt.cameras.iter().map(|c| c.out.clone()).collect();
    let dir = DaemonDir::for_outputs(&rt, &outs)?;
    dir.create()?;
    crate::process::install_signal_handlers();
    let metrics = Metrics::new(&opt.cameras.iter().map(|c| c.name.clone()).collect::<Vec<_>>());
    if let Some(addr) = opt.metrics {
        crate::metrics::serve(addr, metrics.clone())?;
    }
    let view = match &opt.view {
        Some(t) => Some(Arc::new(vo_view::Viewer::open(
            t,
            "vo-daemon",
            Some(vo_view::FramePolicy::DropWhenBusy),
        )?)),
        None => None,
    };
    for c in opt.cameras.iter().filter(|c| c.topic.is_some()) {
        crate::runtime::private_dir(&c.dir).map_err(anyhow::Error::from)?;
        crate::ros2::subscribe(c.topic.as_ref().expect("a topic"), &c.dir)?;
    }
    let ros2 = if opt.ros2.wanted() {
        let names: Vec<String> = opt.cameras.iter().map(|c| c.name.clone()).collect();
        Some(Arc::new(crate::ros2::Ros2Out::open(&opt.ros2, &names)?))
    } else {
        None
    };
    let mut sup = Supervisor {
        opt,
        config,
        ipc: Ipc { root: rt.ipc_root() },
        dir,
        impls: opt.impls.clone(),
        started: Instant::now(),
        restarts: Vec::new(),
        swaps: Vec::new(),
        unconfirmed: Vec::new(),
        metrics,
        view,
        ros2,
    };
    let res = sup.generations();
    sup.final_status();
    if let Some(v) = sup.view.take().and_then(Arc::into_inner) {
        let target = v.target().to_string();
        match v.finish() {
            Ok(skipped) => tracing::info!("rerun view in {target} ({skipped} frames without a thumbnail)"),
            Err(e) => tracing::warn!("rerun view {target}: {e}"),
        }
    }
    res
}

/// What can be refused before anything is locked or started.
fn check(opt: &RunOptions) -> Result<ModelConfig> {
    crate::camera::check_count(opt.cameras.len()).map_err(anyhow::Error::msg)?;
    for cam in &opt.cameras {
        cam.check().map_err(anyhow::Error::msg)?;
    }
    let config = vo_engine::model::check_names(&opt.model)?;
    opt.impls.recheck().map_err(anyhow::Error::msg)?;
    Ok(config)
}

/// Each output belongs to this camera, model, size and format, or is new.
fn check_identities(opt: &RunOptions, config: &ModelConfig) -> Result<()> {
    let model = vo_io::digest::fingerprint(&[&opt.model.join("config.json"), &ModelDir::weights_path(&opt.model)])?;
    for cam in &opt.cameras {
        let id = StreamIdentity {
            camera_dir: cam.dir_identity()?.into_os_string().into_encoded_bytes(),
            model: model.clone(),
            width: config.width,
            height: config.height,
            // Rows in ROS axes are another stream's file; camera axes keep the old name.
            format: match cam.axes {
                vo_io::geometry::Axes::Camera => cam.format.to_string(),
                axes => format!("{}/{axes}", cam.format),
            },
        };
        crate::resume::check_identity(cam, &id)?;
    }
    Ok(())
}

impl Supervisor<'_> {
    fn generations(&mut self) -> Result<()> {
        for generation in 0u32.. {
            match self.generation(generation)? {
                Ended::Stream { drained, left } => return self.finish(drained, left),
                Ended::Swap(swaps) => self.apply(swaps),
                Ended::Died(died) => self.after_death(died)?,
                Ended::Stopped => {
                    tracing::info!("stopped while a stage was starting: nothing was in flight");
                    return Ok(());
                }
            }
        }
        unreachable!("2^32 generations")
    }

    fn finish(&self, drained: bool, left: u32) -> Result<()> {
        if drained {
            if left > 0 {
                tracing::info!("{left} file(s) were waiting; the next run takes them");
            }
            return Ok(());
        }
        let unprocessed = left as usize + self.opt.cameras.iter().map(status::leftover).sum::<usize>();
        if unprocessed > 0 {
            anyhow::bail!(
                "idle, but {unprocessed} file(s) in the camera folders were not processed (still being written, or refused?)"
            );
        }
        Ok(())
    }
}
