//! `vo-daemon run`: starts the stage processes, writes what comes out (the sink), watches the
//! children, and stops cleanly on SIGINT/SIGTERM or after an idle period.

use crate::contract::{Kind, Names, POSES, PoseMsg, STAGE_CNN, STAGE_DECODE, STAGE_LSTM, now_ns};
use crate::link::{self, Input};
use anyhow::{Context, Result, anyhow, bail};
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};
use vo_io::Se3;
use vo_io::poses::{PoseFormat, TumPose, format_kitti_row, format_tum_row};

pub struct RunOptions {
    pub camera_dir: PathBuf,
    pub model: PathBuf,
    pub out: PathBuf,
    pub format: PoseFormat,
    pub events: PathBuf,
    pub status: PathBuf,
    pub exit_after_idle: Option<Duration>,
    pub threads: usize,
    pub settle_ms: u64,
    /// Most frames the LSTM stage computes in one batch (see `contract::MAX_BATCH`).
    pub max_batch: usize,
    /// Implementations to start with (`vo-daemon swap` changes them while running).
    pub impls: Impls,
}

/// Running statistics for `vo-daemon status`.
#[derive(Default, serde::Serialize)]
struct Status {
    pid: u32,
    camera_dir: String,
    out: String,
    frames_written: u64,
    errors: u64,
    files_in_camera_dir: u64,
    lag_files: u64,
    stages: Vec<StageStatus>,
    end_to_end_latency_ms_p50: f64,
    end_to_end_latency_ms_p99: f64,
    updated_unix_s: f64,
}

#[derive(Default, serde::Serialize)]
struct StageStatus {
    stage: String,
    pid: u32,
    frames_per_s: f64,
    latency_ms_p50: f64,
    latency_ms_p99: f64,
}

fn percentile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

struct Stage {
    name: &'static str,
    child: Child,
}

fn spawn(exe: &Path, id: &str, args: &[String]) -> Result<Child> {
    crate::stages::stage_command(exe)
        .arg("--id")
        .arg(id)
        .args(args)
        // Own process group: a terminal's Ctrl-C reaches the daemon only, which then drains.
        .process_group(0)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))
}

/// The file whose existence tells decode to end the stream at the next frame boundary (a
/// signal could interrupt decode while it waits to send).
fn stop_path(opt: &RunOptions) -> PathBuf {
    opt.out.with_extension("state").join("stop")
}

pub fn run(opt: &RunOptions) -> Result<()> {
    if !opt.camera_dir.is_dir() {
        bail!("camera directory {} does not exist", opt.camera_dir.display());
    }
    // Validate the model here so that a bad one is one clear error at start.
    vo_engine::DeepVo::load(&opt.model)?;
    let exe = crate::stages::stage_exe()?;
    let exe = exe.as_path();
    if !exe.exists() {
        bail!(
            "stage executable {} not found (build the vo-daemon package)",
            exe.display()
        );
    }
    // A dead stage restarts the whole pipeline from the durable output (see `prepare_resume`):
    // the frames that were in flight are replayed and the LSTM continues from its saved state.
    let mut restarts = 0;
    let mut generation = 0;
    let mut impls = opt.impls.clone();
    for name in [&impls.decode, &impls.cnn, &impls.lstm] {
        resolve(exe, name, 1)?;
    }
    loop {
        match run_once(opt, exe, generation, &impls) {
            Err(e) if e.downcast_ref::<StageDied>().is_some() && restarts < MAX_RESTARTS => {
                restarts += 1;
                tracing::warn!(
                    "{e:#}; restarting the stages ({restarts}/{MAX_RESTARTS}) and replaying frames in flight"
                );
            }
            Ok(Some((stage, name))) => {
                tracing::info!("swap: {stage} now runs {name}");
                impls.set(&stage, name);
            }
            Ok(None) => return Ok(()),
            Err(e) => return Err(e),
        }
        generation += 1;
    }
}

/// Which implementation each stage runs: a built-in name or the path of an executable that
/// follows the stage contract (see `vo_daemon::contract` and README "Swapping a stage").
#[derive(Clone, Debug)]
pub struct Impls {
    pub decode: String,
    pub cnn: String,
    pub lstm: String,
}

impl Default for Impls {
    fn default() -> Self {
        Self {
            decode: "builtin".into(),
            cnn: "faer".into(),
            lstm: "faer".into(),
        }
    }
}

impl Impls {
    fn set(&mut self, stage: &str, name: String) {
        match stage {
            "decode" => self.decode = name,
            "cnn" => self.cnn = name,
            _ => self.lstm = name,
        }
    }
}

/// Built-in implementations: `faer` (the compute threads of `--threads`) and `faer-1t` (one
/// thread: the same arithmetic, another thread layout). Anything else is an executable path.
pub const BUILTIN_IMPLS: [&str; 3] = ["builtin", "faer", "faer-1t"];

/// The executable and thread count of an implementation.
fn resolve(exe: &Path, name: &str, threads: usize) -> Result<(PathBuf, usize)> {
    match name {
        "builtin" | "faer" => Ok((exe.to_path_buf(), threads)),
        "faer-1t" => Ok((exe.to_path_buf(), 1)),
        path => {
            let p = PathBuf::from(path);
            if !p.is_file() {
                bail!(
                    "implementation {path:?} is neither built in ({}) nor an executable file",
                    BUILTIN_IMPLS.join(", ")
                );
            }
            Ok((p, threads))
        }
    }
}

/// `vo-daemon swap`: asks the running daemon (found by its status file) to swap a stage.
pub fn request_swap(status: &Path, stage: &str, name: &str) -> Result<()> {
    if !["decode", "cnn", "lstm"].contains(&stage) {
        bail!("unknown stage {stage:?} (decode, cnn or lstm)");
    }
    resolve(Path::new("vo-stage"), name, 1)?;
    let ctl = control_path(status);
    crate::stages::write_atomic(
        &ctl,
        serde_json::json!({"stage": stage, "impl": name}).to_string().as_bytes(),
    )?;
    Ok(())
}

fn control_path(status: &Path) -> PathBuf {
    status.with_extension("control.json")
}

/// Stage deaths tolerated in one run before the daemon gives up.
const MAX_RESTARTS: u32 = 20;

/// A stage process ended before the end of the stream.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct StageDied(String);

/// One generation of stage processes; `Some((stage, impl))` when it ended for a swap.
fn run_once(opt: &RunOptions, exe: &Path, generation: u32, impls: &Impls) -> Result<Option<(String, String)>> {
    let id = format!("{}-{generation}", std::process::id());
    let names = Names::new(&id);
    let node = link::node(&format!("daemon-{id}"), true)?;
    let mut poses = Input::<PoseMsg>::open(&node, &names, POSES)?;
    let model = opt.model.display().to_string();
    let threads = opt.threads.to_string();
    let state_dir = opt.out.with_extension("state");
    std::fs::create_dir_all(&state_dir).with_context(|| format!("cannot create {}", state_dir.display()))?;
    let resume = prepare_resume(opt)?;
    let mut lstm_args: Vec<String> = vec![
        "lstm".into(),
        "--model".into(),
        model.clone(),
        "--threads".into(),
        threads.clone(),
    ];
    lstm_args.extend(["--state-dir".into(), state_dir.display().to_string()]);
    // Only when asked, so that an external LSTM stage that does not batch needs no such flag.
    if opt.max_batch != crate::contract::MAX_BATCH {
        lstm_args.extend(["--max-batch".into(), opt.max_batch.to_string()]);
    }
    let _ = std::fs::remove_file(stop_path(opt));
    let mut decode_args: Vec<String> = vec![
        "decode".into(),
        "--camera-dir".into(),
        opt.camera_dir.display().to_string(),
        "--model".into(),
        model.clone(),
        "--sequence".into(),
        std::process::id().to_string(),
        "--settle-ms".into(),
        opt.settle_ms.to_string(),
        "--stop-file".into(),
        stop_path(opt).display().to_string(),
    ];
    if let Some((r, last_pose_frame)) = &resume {
        let rp = state_dir.join("resume.json");
        crate::stages::write_atomic(&rp, &serde_json::to_vec(r)?)?;
        decode_args.extend(["--resume".into(), rp.display().to_string()]);
        lstm_args.extend(["--resume-frame".into(), last_pose_frame.to_string()]);
        tracing::info!(
            "resuming after frame {} ({} files done)",
            r.next_frame - 1,
            r.done.len()
        );
    }
    let (lstm_exe, lstm_threads) = resolve(exe, &impls.lstm, opt.threads)?;
    let (cnn_exe, cnn_threads) = resolve(exe, &impls.cnn, opt.threads)?;
    let (decode_exe, _) = resolve(exe, &impls.decode, opt.threads)?;
    lstm_args[4] = lstm_threads.to_string();
    let _ = threads;
    let cnn_args: Vec<String> = vec![
        "cnn".into(),
        "--model".into(),
        model,
        "--threads".into(),
        cnn_threads.to_string(),
    ];
    let mut stages = vec![
        Stage {
            name: "lstm",
            child: spawn(&lstm_exe, &id, &lstm_args)?,
        },
        Stage {
            name: "cnn",
            child: spawn(&cnn_exe, &id, &cnn_args)?,
        },
        Stage {
            name: "decode",
            child: spawn(&decode_exe, &id, &decode_args)?,
        },
    ];
    tracing::info!(
        "vo-daemon {id}: stages lstm={} cnn={} decode={}, camera {} -> {}",
        stages[0].child.id(),
        stages[1].child.id(),
        stages[2].child.id(),
        opt.camera_dir.display(),
        opt.out.display()
    );
    let res = sink_loop(opt, &node, &mut poses, &mut stages);
    // Our subscriber going away is what lets the stages, lingering on their last samples, exit.
    drop(poses);
    if res.is_err() {
        for s in &mut stages {
            let _ = s.child.kill();
        }
    }
    for s in &mut stages {
        let st = s.child.wait()?;
        if res.is_ok() && !st.success() {
            bail!("stage {} exited with {st}", s.name);
        }
    }
    if res.is_err() {
        // Free what the killed stages held in shared memory.
        let _ = node.try_cleanup_dead_nodes();
    }
    drop(node);
    res
}

fn sink_loop(
    opt: &RunOptions,
    node: &link::Node,
    poses: &mut Input<PoseMsg>,
    stages: &mut [Stage],
) -> Result<Option<(String, String)>> {
    let mut swap: Option<(String, String)> = None;
    let mut signalled = false;
    let open = |p: &Path| {
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(p)
            .with_context(|| format!("cannot open {}", p.display()))
    };
    let mut traj = open(&opt.out)?;
    let mut events = open(&opt.events)?;
    if opt.format == PoseFormat::Tum && traj.metadata()?.len() == 0 {
        writeln!(traj, "# timestamp tx ty tz qx qy qz qw")?;
    }
    let mut last_activity = Instant::now();
    let mut stopping = false;
    let mut status = Status {
        pid: std::process::id(),
        camera_dir: opt.camera_dir.display().to_string(),
        out: opt.out.display().to_string(),
        ..Default::default()
    };
    let mut lat = Recent::default();
    let mut stage_ms: [Recent; 3] = Default::default();
    let started = Instant::now();
    let mut last_status = Instant::now() - Duration::from_secs(10);
    loop {
        if let Some(sample) = poses.next(Duration::from_millis(50))? {
            last_activity = Instant::now();
            let hdr = *sample.user_header();
            let name = hdr.name();
            match hdr.kind() {
                Some(Kind::Data) => {
                    let msg = sample
                        .payload()
                        .first()
                        .copied()
                        .ok_or_else(|| anyhow!("empty pose sample"))?;
                    drop(sample);
                    let pose = Se3::from_kitti_row(&msg.absolute);
                    let row = match opt.format {
                        PoseFormat::Kitti => format_kitti_row(&pose),
                        PoseFormat::Tum => format_tum_row(&TumPose::from_se3(hdr.capture_ns as f64 * 1e-9, &pose)),
                    };
                    writeln!(traj, "{row}").with_context(|| format!("cannot write {}", opt.out.display()))?;
                    traj.sync_data()?;
                    let written = now_ns();
                    let latency = (written.saturating_sub(hdr.arrival_ns)) as f64 * 1e-6;
                    let ms = |i: usize| hdr.stage_ns[i] as f64 * 1e-6;
                    let rec = serde_json::json!({
                        "frame": hdr.frame, "file": name, "decode_ms": ms(STAGE_DECODE), "cnn_ms": ms(STAGE_CNN),
                        "lstm_ms": ms(STAGE_LSTM), "lstm_batch": hdr.batch, "latency_ms": latency, "written_ns": written,
                        "producer": hdr.producer(),
                    });
                    writeln!(events, "{rec}")?;
                    events.sync_data()?;
                    lat.push(latency);
                    for (v, i) in stage_ms.iter_mut().zip([STAGE_DECODE, STAGE_CNN, STAGE_LSTM]) {
                        v.push(ms(i));
                    }
                    status.frames_written += 1;
                }
                Some(Kind::Error) => {
                    drop(sample);
                    let rec = serde_json::json!({"frame": hdr.frame, "file": name, "error": hdr.error()});
                    tracing::warn!("frame {} ({name}): {}", hdr.frame, hdr.error());
                    writeln!(events, "{rec}")?;
                    events.sync_data()?;
                    status.errors += 1;
                }
                Some(Kind::End) => {
                    drop(sample);
                    events.flush()?;
                    traj.sync_all()?;
                    tracing::info!(
                        "end of stream: {} poses, {} errors",
                        status.frames_written,
                        status.errors
                    );
                    write_status(opt, &mut status, &lat, &stage_ms, started, stages);
                    return Ok(swap);
                }
                Some(Kind::Context) | None => bail!("unexpected sample kind {}", hdr.kind),
            }
        }
        if !stopping && let Ok(text) = std::fs::read_to_string(control_path(&opt.status)) {
            let _ = std::fs::remove_file(control_path(&opt.status));
            let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
            let (stage, name) = (v["stage"].as_str().unwrap_or(""), v["impl"].as_str().unwrap_or(""));
            let exe = crate::stages::stage_exe()?;
            match resolve(&exe, name, 1) {
                Ok(_) if ["decode", "cnn", "lstm"].contains(&stage) => {
                    tracing::info!("swap {stage} -> {name} requested: draining to a frame boundary");
                    swap = Some((stage.to_owned(), name.to_owned()));
                    stopping = true;
                }
                Ok(_) => tracing::error!("swap request for unknown stage {stage:?} ignored"),
                Err(e) => tracing::error!("swap request ignored: {e:#}"),
            }
        }
        if !stopping && node.wait(Duration::ZERO).is_err() {
            tracing::info!("termination requested: draining");
            stopping = true;
        }
        if !stopping
            && let Some(idle) = opt.exit_after_idle
            && last_activity.elapsed() >= idle
        {
            tracing::info!("idle for {idle:?}: draining");
            stopping = true;
        }
        if stopping && !signalled {
            std::fs::write(stop_path(opt), b"")?;
            signalled = true;
        }
        for s in stages.iter_mut() {
            if let Some(st) = s.child.try_wait()? {
                if !st.success() {
                    return Err(StageDied(format!("stage {} (pid {}) died: {st}", s.name, s.child.id())).into());
                }
                if s.name != "decode" {
                    return Err(StageDied(format!("stage {} ended before the end of the stream", s.name)).into());
                }
            }
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            write_status(opt, &mut status, &lat, &stage_ms, started, stages);
        }
    }
}

/// The last [`Recent::KEEP`] values of a timing and how many there were in all: status
/// percentiles are over recent frames, and a daemon that runs for days keeps flat memory.
#[derive(Default)]
struct Recent {
    values: std::collections::VecDeque<f64>,
    count: u64,
}

impl Recent {
    const KEEP: usize = 200;

    fn push(&mut self, v: f64) {
        if self.values.len() == Self::KEEP {
            self.values.pop_front();
        }
        self.values.push_back(v);
        self.count += 1;
    }
}

fn write_status(
    opt: &RunOptions,
    st: &mut Status,
    lat: &Recent,
    stage_ms: &[Recent; 3],
    started: Instant,
    stages: &[Stage],
) {
    let tail = |r: &Recent| r.values.iter().copied().collect::<Vec<f64>>();
    st.files_in_camera_dir = vo_io::dataset::count_images(&opt.camera_dir).map_or(0, |n| n as u64);
    st.lag_files = st.files_in_camera_dir.saturating_sub(st.frames_written + st.errors);
    st.end_to_end_latency_ms_p50 = percentile(&tail(lat), 0.5);
    st.end_to_end_latency_ms_p99 = percentile(&tail(lat), 0.99);
    let elapsed = started.elapsed().as_secs_f64().max(1e-9);
    st.stages = ["decode", "cnn", "lstm"]
        .iter()
        .zip(stage_ms.iter())
        .map(|(name, v)| StageStatus {
            stage: name.to_string(),
            pid: stages.iter().find(|s| s.name == *name).map_or(0, |s| s.child.id()),
            frames_per_s: v.count as f64 / elapsed,
            latency_ms_p50: percentile(&tail(v), 0.5),
            latency_ms_p99: percentile(&tail(v), 0.99),
        })
        .collect();
    st.updated_unix_s = now_ns() as f64 * 1e-9;
    if let Some(d) = opt.status.parent() {
        let _ = std::fs::create_dir_all(d);
    }
    let tmp = opt.status.with_extension("json.tmp");
    if std::fs::write(&tmp, serde_json::to_string_pretty(st).unwrap_or_default()).is_ok() {
        let _ = std::fs::rename(&tmp, &opt.status);
    }
}

/// Cuts a file after its last newline: a kill -9 during a write leaves at most a torn last line.
fn repair_torn(path: &Path) -> Result<()> {
    let Ok(bytes) = std::fs::read(path) else { return Ok(()) };
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        tracing::warn!(
            "{}: removing a torn last line ({} bytes)",
            path.display(),
            bytes.len() - keep
        );
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        f.set_len(keep as u64)?;
        f.sync_all()?;
    }
    Ok(())
}

/// Keeps the first `n` lines of a file.
fn truncate_lines(path: &Path, n: usize) -> Result<()> {
    let text = std::fs::read_to_string(path)?;
    let keep: usize = text.split_inclusive('\n').take(n).map(str::len).sum();
    let f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.set_len(keep as u64)?;
    f.sync_all()?;
    Ok(())
}

/// From the output of an earlier run of the same stream: where to continue so that no frame
/// is written twice or skipped. The event log says which files were done (poses and errors, in
/// frame order); the trajectory, written before the event, may be one pose ahead, which is
/// dropped and redone. Returns the decode resume point and the frame whose LSTM state to load.
fn prepare_resume(opt: &RunOptions) -> Result<Option<(crate::stages::Resume, u64)>> {
    if !opt.events.exists() {
        return Ok(None);
    }
    repair_torn(&opt.out)?;
    repair_torn(&opt.events)?;
    let text = std::fs::read_to_string(&opt.events)?;
    let mut done = Vec::new();
    let mut last_pose: Option<(u64, String)> = None;
    let mut last_frame = None;
    let mut poses_logged = 0usize;
    for (i, line) in text.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not a JSON event", opt.events.display(), i + 1))?;
        let frame = v["frame"]
            .as_u64()
            .with_context(|| format!("{}:{}: no frame", opt.events.display(), i + 1))?;
        let file = v["file"].as_str().unwrap_or_default().to_owned();
        if v.get("error").is_none() {
            last_pose = Some((frame, file.clone()));
            poses_logged += 1;
        }
        last_frame = Some(frame);
        done.push(file);
    }
    let traj_rows = std::fs::read_to_string(&opt.out)
        .map(|t| {
            t.lines()
                .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
                .count()
        })
        .unwrap_or(0);
    if traj_rows > poses_logged {
        let header = usize::from(opt.format == PoseFormat::Tum);
        tracing::warn!(
            "{}: dropping {} pose(s) without an event record",
            opt.out.display(),
            traj_rows - poses_logged
        );
        truncate_lines(&opt.out, poses_logged + header)?;
    } else if traj_rows < poses_logged {
        bail!(
            "{} has {traj_rows} poses but {} records {poses_logged}: not the output of this stream",
            opt.out.display(),
            opt.events.display()
        );
    }
    let (Some(last), Some((pose_frame, ctx))) = (last_frame, last_pose) else {
        return Ok(None);
    };
    Ok(Some((
        crate::stages::Resume {
            next_frame: last + 1,
            done,
            context: Some(ctx),
        },
        pose_frame,
    )))
}

/// Default place of the status file, shared by `run` and `status`.
pub fn default_status_path() -> PathBuf {
    let uid = unsafe { libc::getuid() };
    std::env::temp_dir().join(format!("deepvo-{uid}")).join("status.json")
}
