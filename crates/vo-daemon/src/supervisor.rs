//! `vo-daemon run`: owns the outputs, starts the stage processes, writes what comes out (the
//! sink), watches the children and restarts them, swaps implementations on request, and stops
//! cleanly on SIGINT/SIGTERM (a second one forces) or once decode reports the cameras idle.
//!
//! Every start of the stages — the first, after a crash, after a swap — goes through the same
//! path: [`crate::resume::prepare`] turns each stream's durable output into a resume point,
//! and the stages continue from it.

use crate::camera::Camera;
use crate::contract::{FrameHeader, Kind, Link, Names, PoseMsg, Stage, now_ns};
use crate::control::DaemonDir;
use crate::durable::StreamIdentity;
use crate::impls::Impls;
use crate::link::{Input, Ipc, Service, publishers};
use crate::lock::OutputLock;
use crate::metrics::Metrics;
use crate::process::{builtin_stage_exe, proc_state, signals};
use crate::records::{CameraStatus, StageStatus, Status, SwapOutcome};
use crate::resume::Resumed;
use crate::runtime::RuntimeDir;
use crate::sink::{CameraSink, Recent};
use crate::stage_cli::{CnnArgs, DecodeArgs, LstmArgs, StageArgs, StageCli};
use anyhow::{Context, Result, anyhow, bail};
use std::path::PathBuf;
use std::process::Child;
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
    /// Where to serve `/metrics`, if anywhere.
    pub metrics: Option<std::net::SocketAddr>,
    /// Where to log the rerun view, if anywhere.
    pub view: Option<vo_view::ViewTarget>,
}

/// More stage crashes than this within [`RESTART_WINDOW`] and the daemon gives up.
const MAX_RESTARTS: usize = 20;
const RESTART_WINDOW: Duration = Duration::from_secs(600);
/// The pipeline counts as stalled after this long without a pose while files wait.
const STALL: Duration = Duration::from_secs(10);
/// How long a stage asked to end may take before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// A stage process ended before the end of the stream.
#[derive(Debug, thiserror::Error)]
#[error("stage {stage} (pid {pid}) {what}")]
struct StageDied {
    stage: Stage,
    pid: u32,
    what: String,
    /// Whether it had connected its output (a crash) or not (a failed start).
    ready: bool,
}

/// How a generation of stages ended.
enum Ended {
    /// The stream ended: a drain asked for, or decode found the cameras idle.
    Stream { drained: bool, left: u32 },
    /// Drained for these swaps.
    Swap(Vec<(String, Stage, String, Impls)>),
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
    unconfirmed: Vec<(SwapOutcome, Impls)>,
    metrics: Arc<Metrics>,
    view: Option<Arc<vo_view::Viewer>>,
}

/// Runs the daemon until the stream ends; see the module doc.
pub fn run(opt: &RunOptions) -> Result<()> {
    for cam in &opt.cameras {
        cam.check().map_err(anyhow::Error::msg)?;
    }
    let config = vo_engine::model::check_names(&opt.model)?;
    opt.impls.recheck().map_err(anyhow::Error::msg)?;
    let rt = RuntimeDir::open()?;
    let _locks = opt
        .cameras
        .iter()
        .map(|c| OutputLock::acquire(&c.out, &c.state))
        .collect::<Result<Vec<_>, _>>()?;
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

impl Supervisor<'_> {
    fn generations(&mut self) -> Result<()> {
        let mut generation = 0u32;
        loop {
            let res = self.generation(generation);
            generation += 1;
            match res {
                Ok(Ended::Stream { drained, left }) => return self.finish(drained, left),
                Ok(Ended::Swap(swaps)) => {
                    for (request, stage, implementation, impls) in swaps {
                        tracing::info!("swap: {stage} → {implementation}");
                        self.impls = impls.clone();
                        let o = SwapOutcome {
                            request,
                            stage,
                            implementation,
                            error: None,
                        };
                        self.unconfirmed.push((o, impls));
                    }
                }
                Err(e) => match e.downcast::<StageDied>() {
                    Ok(died) => self.after_death(died)?,
                    Err(e) => return Err(e),
                },
            }
        }
    }

    /// A stage died: fall back from a swap that failed to start, or restart after a crash.
    fn after_death(&mut self, died: StageDied) -> Result<()> {
        if !died.ready {
            if let Some(pos) = self.unconfirmed.iter().position(|(o, _)| o.stage == died.stage) {
                let (mut o, _) = self.unconfirmed.remove(pos);
                let back = self.previous_impls(died.stage);
                let err = format!("{died}; {} stays on {}", died.stage, back.name(died.stage));
                tracing::error!("swap to {} failed: {err}", o.implementation);
                o.error = Some(err);
                self.metrics.swap(o.stage, "failed");
                self.swaps.push(o);
                self.impls = back;
                return Ok(());
            }
            bail!("stage {} failed to start: {}", died.stage, died.what);
        }
        let now = Instant::now();
        self.restarts.retain(|t| now.duration_since(*t) < RESTART_WINDOW);
        if self.restarts.len() >= MAX_RESTARTS {
            bail!("{died}; {MAX_RESTARTS} restarts within {RESTART_WINDOW:?}: giving up");
        }
        self.restarts.push(now);
        self.metrics.restart();
        tracing::warn!(
            "{died}; restarting the stages ({}/{MAX_RESTARTS}) and replaying the frames in flight",
            self.restarts.len()
        );
        Ok(())
    }

    /// The implementations before the unconfirmed swap of `stage`.
    fn previous_impls(&self, stage: Stage) -> Impls {
        let mut back = self.impls.clone();
        let confirmed_or_start = self
            .swaps
            .iter()
            .rev()
            .find(|o| o.stage == stage && o.error.is_none())
            .map(|o| o.implementation.clone())
            .unwrap_or_else(|| self.opt.impls.name(stage));
        if let Ok(b) = self.impls.with(stage, &confirmed_or_start) {
            back = b;
        }
        back
    }

    fn finish(&self, drained: bool, left: u32) -> Result<()> {
        if drained {
            if left > 0 {
                tracing::info!("{left} file(s) were waiting; the next run takes them");
            }
            return Ok(());
        }
        let unprocessed = left as usize + self.opt.cameras.iter().map(leftover).sum::<usize>();
        if unprocessed > 0 {
            bail!(
                "idle, but {unprocessed} file(s) in the camera folders were not processed (still being written, or refused?)"
            );
        }
        Ok(())
    }

    /// The stage command lines of generation `id`.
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
        vec![
            (
                Stage::Lstm,
                exe(Stage::Lstm),
                line(StageArgs::Lstm(LstmArgs {
                    model: o.model.clone(),
                    threads: o.lstm_threads,
                    implementation: self.impls.lstm.builtin().copied(),
                    state_dirs: states.clone(),
                    max_batch: o.max_batch,
                })),
            ),
            (
                Stage::Cnn,
                exe(Stage::Cnn),
                line(StageArgs::Cnn(CnnArgs {
                    model: o.model.clone(),
                    threads: o.cnn_threads,
                    implementation: self.impls.cnn.builtin().copied(),
                })),
            ),
            (
                Stage::Decode,
                exe(Stage::Decode),
                line(StageArgs::Decode(DecodeArgs {
                    camera_dirs: o.cameras.iter().map(|c| c.dir.clone()).collect(),
                    state_dirs: states,
                    model: o.model.clone(),
                    sequence: std::process::id() as u64,
                    settle_ms: o.settle_ms,
                    retry_ms: o.retry_ms,
                    exit_after_idle_ms: o.exit_after_idle.map(|d| d.as_millis() as u64),
                    stop_file: Some(stop),
                })),
            ),
        ]
    }

    /// One generation of stage processes, from the durable output to the end of the stream.
    fn generation(&mut self, generation: u32) -> Result<Ended> {
        let id = format!("{}-{generation}", std::process::id());
        let names = Names::new(&id);
        let node = self.ipc.node(&format!("daemon-{id}"), false)?;
        let mut poses = Input::<PoseMsg>::open(&node, &names, Link::Poses)?;
        let probes = Probes {
            frames: crate::link::service::<f32>(&node, &names, Link::Frames)?,
            features: crate::link::service::<f32>(&node, &names, Link::Features)?,
        };
        let mut sinks = Vec::new();
        for cam in &self.opt.cameras {
            let r: Resumed = crate::resume::prepare(cam, &self.config)?;
            sinks.push(CameraSink::open(cam, &r, self.metrics.clone(), self.view.clone())?);
        }
        let _ = std::fs::remove_file(self.dir.stop_file());
        self.impls.recheck().map_err(anyhow::Error::msg)?;
        let mut stages = Vec::new();
        for (stage, exe, cli) in self.stage_lines(&id, self.dir.stop_file()) {
            match crate::process::spawn_stage(&exe, &cli) {
                Ok(child) => stages.push(Running {
                    stage,
                    child,
                    ready: false,
                }),
                Err(e) => {
                    kill_all(&mut stages);
                    return Err(StageDied {
                        stage,
                        pid: 0,
                        what: format!("could not start: {e:#}"),
                        ready: false,
                    }
                    .into());
                }
            }
        }
        tracing::info!(
            "vo-daemon {id}: decode={} cnn={} lstm={}, {} camera(s), model {}",
            self.impls.decode,
            self.impls.cnn,
            self.impls.lstm,
            self.opt.cameras.len(),
            self.opt.model.display()
        );
        let res = self.sink_loop(&mut poses, &probes, &mut sinks, &mut stages);
        // Our subscriber going away is what lets the stages, lingering on their last samples, exit.
        drop(poses);
        if res.is_err() {
            kill_all(&mut stages);
        }
        for s in &mut stages {
            let st = s.child.wait()?;
            if res.is_ok() && !st.success() {
                bail!("stage {} exited with {st}", s.stage);
            }
        }
        if res.is_err() {
            // Free what the killed stages held in shared memory.
            let _ = node.try_cleanup_dead_nodes();
        }
        res
    }

    fn sink_loop(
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
                        for s in sinks.iter_mut() {
                            s.sync()?;
                        }
                        self.write_status(sinks, stages);
                        return Ok(if swaps.is_empty() {
                            Ended::Stream {
                                drained: drain,
                                left: hdr.backlog,
                            }
                        } else {
                            Ended::Swap(swaps)
                        });
                    }
                    Some(Kind::Context) | None => bail!("unexpected sample kind {}", hdr.kind),
                }
            }
            if !drain && self.take_swaps(&mut swaps) {
                tracing::info!("swap requested: draining to a frame boundary");
                drain = true;
            }
            match signals() {
                0 => {}
                1 if !drain => {
                    tracing::info!("termination requested: draining (a second signal forces the exit)");
                    drain = true;
                }
                1 => {}
                _ => {
                    kill_all(stages);
                    bail!("second termination signal: stages killed, frames in flight not written");
                }
            }
            if drain && !self.dir.stop_file().exists() {
                std::fs::write(self.dir.stop_file(), b"").context("cannot ask decode to stop")?;
            }
            self.watch_stages(poses, probes, stages)?;
            if last_status.elapsed() >= Duration::from_secs(1) {
                last_status = Instant::now();
                self.write_status(sinks, stages);
            }
        }
    }

    /// Valid swap requests join `swaps`; refused ones are answered at once. True if any joined.
    fn take_swaps(&mut self, swaps: &mut Vec<(String, Stage, String, Impls)>) -> bool {
        let mut any = false;
        for (request, parsed) in self.dir.take_requests() {
            let base = swaps.last().map_or(&self.impls, |s| &s.3).clone();
            let checked = parsed.and_then(|r| base.with(r.stage, &r.implementation).map(|i| (r, i)));
            match checked {
                Ok((r, impls)) => {
                    tracing::info!("swap {} → {} requested ({request})", r.stage, r.implementation);
                    swaps.push((request, r.stage, r.implementation, impls));
                    any = true;
                }
                Err(why) => {
                    tracing::error!("swap request {request} refused: {why}");
                    self.metrics.swap(Stage::Cnn, "refused");
                    self.swaps.push(SwapOutcome {
                        request,
                        stage: Stage::Cnn,
                        implementation: String::new(),
                        error: Some(why),
                    });
                }
            }
        }
        any
    }

    /// Notices stages that are ready (confirming swaps) or that ended early.
    fn watch_stages(&mut self, poses: &Input<PoseMsg>, probes: &Probes, stages: &mut [Running]) -> Result<()> {
        for s in stages.iter_mut() {
            if !s.ready {
                s.ready = match s.stage {
                    Stage::Decode => publishers(&probes.frames) > 0,
                    Stage::Cnn => publishers(&probes.features) > 0,
                    Stage::Lstm => publishers(&poses.service) > 0,
                };
                if s.ready
                    && let Some(pos) = self.unconfirmed.iter().position(|(o, _)| o.stage == s.stage)
                {
                    let (o, _) = self.unconfirmed.remove(pos);
                    tracing::info!("swap: {} now runs {}", o.stage, o.implementation);
                    self.metrics.swap(o.stage, "done");
                    self.swaps.push(o);
                }
            }
            if let Some(st) = s.child.try_wait()? {
                if st.success() && s.stage == Stage::Decode {
                    continue; // decode ends after sending the end of the stream
                }
                return Err(StageDied {
                    stage: s.stage,
                    pid: s.child.id(),
                    what: if st.success() {
                        "ended before the end of the stream".into()
                    } else {
                        format!("died: {st}")
                    },
                    ready: s.ready,
                }
                .into());
            }
        }
        Ok(())
    }

    fn status(&self, sinks: &[CameraSink], stages: &[Running]) -> Status {
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let cameras = sinks
            .iter()
            .map(|s| {
                let files = vo_io::dataset::count_images(&s.cam.dir).map_or(0, |n| n as u64);
                let lag = files.saturating_sub(s.poses + s.errors);
                let stalled = s.last_pose.map_or(self.started.elapsed(), |t| t.elapsed());
                CameraStatus {
                    name: s.cam.name.clone(),
                    camera_dir: s.cam.dir.display().to_string(),
                    out: s.cam.out.display().to_string(),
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
            })
            .collect();
        let stages = Stage::ALL
            .iter()
            .map(|&stage| {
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
            })
            .collect();
        Status {
            pid: std::process::id(),
            running: true,
            cameras,
            stages,
            restarts: self.restarts.len() as u32,
            swaps: self.swaps.clone(),
            updated_unix_s: now_ns() as f64 * 1e-9,
        }
    }

    fn write_status(&self, sinks: &[CameraSink], stages: &[Running]) {
        let st = self.status(sinks, stages);
        for c in &st.cameras {
            self.metrics.backlog(&c.name, c.lag_files);
        }
        if let Err(e) = self.dir.write_status(&st) {
            tracing::warn!("cannot write the status file: {e:#}");
        }
    }

    /// The status after the daemon's last generation: not running.
    fn final_status(&self) {
        if let Ok(Some(mut st)) = self.dir.read_status() {
            st.running = false;
            st.swaps = self.swaps.clone();
            st.updated_unix_s = now_ns() as f64 * 1e-9;
            let _ = self.dir.write_status(&st);
        }
    }
}

/// The daemon's views of the two stage outputs it does not subscribe to.
struct Probes {
    frames: Service<f32>,
    features: Service<f32>,
}

struct Running {
    stage: Stage,
    child: Child,
    /// Its output link has a publisher: loaded and connected.
    ready: bool,
}

/// Asks every stage to end (SIGTERM, which a built-in stage never takes half-way through
/// creating its iceoryx2 node, so what it leaves is cleanable) and kills what is still there
/// after [`STOP_GRACE`].
fn kill_all(stages: &mut [Running]) {
    for s in stages.iter() {
        // SAFETY: a signal to a child we have not yet waited for (its pid is still ours).
        unsafe {
            libc::kill(s.child.id() as libc::pid_t, libc::SIGTERM);
        }
    }
    let start = Instant::now();
    while start.elapsed() < STOP_GRACE && stages.iter_mut().any(|s| matches!(s.child.try_wait(), Ok(None))) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for s in stages {
        let _ = s.child.kill();
    }
}

/// Image files of `cam` named after its last done frame (none done: all of them).
fn leftover(cam: &Camera) -> usize {
    let last = std::fs::read_to_string(cam.state.journal())
        .ok()
        .and_then(|t| {
            t.lines()
                .last()
                .and_then(|l| serde_json::from_str::<crate::durable::JournalEntry>(l).ok())
        })
        .map(|e| e.file);
    std::fs::read_dir(&cam.dir)
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str().map(str::to_owned))
                .filter(|n| vo_io::dataset::is_image_name(n))
                .filter(|n| {
                    last.as_deref()
                        .is_none_or(|l| vo_io::dataset::natural_cmp(n, l).is_gt())
                })
                .count()
        })
        .unwrap_or(0)
}
