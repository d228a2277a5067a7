//! `vo-daemon`: the streaming DeepVO pipeline on camera directories.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::os::unix::ffi::{OsStrExt, OsStringExt};
use std::path::PathBuf;
use std::time::Duration;
use vo_daemon::camera::Camera;
use vo_daemon::contract::Stage;
use vo_daemon::control;
use vo_daemon::impls::{Choice, DecodeImpl, Impls};
use vo_daemon::records::SwapRequest;
use vo_daemon::runtime::RuntimeDir;
use vo_daemon::stage_cli::defaults;
use vo_daemon::supervisor::{self, RunOptions};
use vo_io::poses::PoseFormat;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Streaming DeepVO: decode, CNN and LSTM as separate processes over iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Process the images already in the camera directories, then new ones as they appear,
    /// until SIGINT/SIGTERM (drains what is in flight, exits 0; a second signal forces) or
    /// --exit-after-idle. One daemon per output: a second one on the same --out is refused.
    Run(Box<RunArgs>),
    /// Swap a stage of the running daemon: it drains to a frame boundary, starts the new
    /// implementation, hands the LSTM state over and continues with no frame lost or repeated.
    /// Waits for the daemon's answer; if the new implementation fails to start, the old one
    /// goes on and the command fails.
    Swap {
        /// decode | cnn | lstm
        stage: Stage,
        /// A built-in implementation (cnn: fast, reference; lstm: f32, f16; decode: image), or
        /// the path of an executable that speaks the stage contract (yours or root's, not
        /// writable by others).
        #[arg(long = "impl")]
        implementation: String,
        /// The daemon writing this trajectory (needed when several run).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Return once the request is queued.
        #[arg(long)]
        no_wait: bool,
    },
    /// First run: render an unseen synthetic drive into a fresh camera directory at 10 Hz,
    /// run the daemon on it with the bundled model, then print the KITTI metrics against the
    /// drive's ground truth and write the trajectory and plots into --out.
    Demo {
        /// Output folder (trajectory, ground truth, plots, metrics.json, daemon.log).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Model directory [default: the bundled models/deepvo-synth].
        #[arg(long)]
        model: Option<PathBuf>,
        /// Frames of the drive (10 per second of driving).
        #[arg(long, default_value_t = 600)]
        frames: usize,
        /// Drive seed; the bundled model was trained on seeds 1-20 and validated on 21-22.
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// Frames per second the camera writes (0: as fast as possible).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Compute threads of the CNN and LSTM stages.
        #[arg(long, default_value_t = defaults::THREADS)]
        threads: usize,
    },
    /// Per camera frames/s, latency and backlog, per stage pid, implementation and state, of
    /// the running (or last) daemon.
    Status {
        /// The daemon writing this trajectory (default: the only running one, or the last).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

fn idle_secs(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1e6 {
        Ok(v)
    } else {
        Err(format!("{s}: seconds between 0 and 1e6"))
    }
}

/// A camera name names files: letters, digits, `-` and `_`.
fn check_camera_name(name: &str) -> Result<()> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
        bail!("camera name {name:?}: letters, digits, - and _ only");
    }
    Ok(())
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Folder the camera writes into; natural sort order of names is capture order.
    #[arg(long, required_unless_present = "cameras", conflicts_with = "cameras")]
    camera_dir: Option<PathBuf>,
    /// Trajectory file (appended, fsynced per pose) for --camera-dir.
    #[arg(long, requires = "camera_dir")]
    out: Option<PathBuf>,
    /// JSON-lines event log for --camera-dir [default: OUT with extension events.jsonl].
    #[arg(long, requires = "camera_dir")]
    events: Option<PathBuf>,
    /// Several cameras, `NAME=DIR` each (repeat), served by one set of stages; each writes
    /// OUT_DIR/NAME.txt and OUT_DIR/NAME.events.jsonl. `NAME=ros2:/camera/image_raw` takes
    /// sensor_msgs/msg/Image from a ROS 2 topic (rgb8, bgr8, rgba8, bgra8, mono8, mono16),
    /// `NAME=ros2-compressed:/topic` (or a topic ending in /compressed) CompressedImage (png,
    /// jpeg); received images are spooled durably into OUT_DIR/NAME.spool first. Needs a build
    /// with `--features ros2`.
    #[arg(long = "camera", value_name = "NAME=DIR", requires = "out_dir")]
    cameras: Vec<OsString>,
    /// Output folder for --camera.
    #[arg(long)]
    out_dir: Option<PathBuf>,
    #[arg(long)]
    model: PathBuf,
    /// kitti | tum (TUM uses each file's modification time as its timestamp).
    #[arg(long, default_value = "kitti")]
    format: PoseFormat,
    /// Axes of the written poses: camera (x right, y down, z forward; KITTI's) or ros (x
    /// forward, y left, z up; REP 103, for --format tum).
    #[arg(long, default_value = "camera")]
    frame: vo_io::geometry::Axes,
    /// End once every stage is ready and no file was complete, waiting or being written for
    /// this many seconds (what was taken is still written).
    #[arg(long, value_parser = idle_secs)]
    exit_after_idle: Option<f64>,
    /// Compute threads of the CNN and LSTM stages.
    #[arg(long, default_value_t = defaults::THREADS)]
    threads: usize,
    /// Threads of the CNN stage (default: --threads).
    #[arg(long)]
    cnn_threads: Option<usize>,
    /// Threads of the LSTM stage (default: --threads). The two stages share the cores: more
    /// threads than cores in all makes both wait for each other's time slices.
    #[arg(long)]
    lstm_threads: Option<usize>,
    /// A file written in place is complete once its size is stable this long (ms).
    #[arg(long, default_value_t = defaults::SETTLE_MS)]
    settle_ms: u64,
    /// A file that could not be read is read again if it changes within this long (ms),
    /// holding back the files after it; then it is reported as bad.
    #[arg(long, default_value_t = defaults::RETRY_MS)]
    retry_ms: u64,
    /// CNN implementation (built-in name or an executable).
    #[arg(long, default_value_t = Choice::Builtin(vo_engine::CnnImpl::default()), value_parser = |s: &str| Choice::<vo_engine::CnnImpl>::parse(Stage::Cnn, s))]
    cnn_impl: Choice<vo_engine::CnnImpl>,
    /// LSTM implementation (built-in name or an executable).
    #[arg(long, default_value_t = Choice::Builtin(vo_engine::LstmImpl::default()), value_parser = |s: &str| Choice::<vo_engine::LstmImpl>::parse(Stage::Lstm, s))]
    lstm_impl: Choice<vo_engine::LstmImpl>,
    /// Decode implementation (built-in name or an executable).
    #[arg(long, default_value_t = Choice::Builtin(DecodeImpl), value_parser = |s: &str| Choice::<DecodeImpl>::parse(Stage::Decode, s))]
    decode_impl: Choice<DecodeImpl>,
    /// Most frames the LSTM computes together while files wait behind them (one pass over
    /// its weights per batch; the same numbers). 1 answers every frame at once, for the
    /// lowest latency when the camera outruns the CNN.
    #[arg(long, default_value_t = defaults::MAX_BATCH, value_parser = clap::value_parser!(u32).range(1..=64))]
    max_batch: u32,
    /// A stage not connected this many seconds after its start failed to start: a swap to
    /// it fails and the old implementation goes on; at the first start the daemon exits 1.
    #[arg(long, default_value_t = 120.0, value_parser = idle_secs)]
    start_timeout: f64,
    /// Serve Prometheus/OpenMetrics text at http://ADDR/metrics: poses and errors by kind per
    /// camera, latency and per-stage time histograms, backlog, restarts, swaps. PORT alone
    /// binds 127.0.0.1 (loopback); give an address to expose it.
    #[arg(long, value_name = "[ADDR:]PORT", value_parser = vo_daemon::metrics::parse_addr)]
    metrics: Option<std::net::SocketAddr>,
    /// Per frame in rerun: camera pose, trajectory, frame thumbnail, stage times, latency.
    #[command(flatten)]
    view: vo_view::ViewArgs,
    /// Publish nav_msgs/msg/Odometry per pose on this ROS 2 topic (reliable, keep-last 10;
    /// /vo/NAME/odom per camera when there are several). ROS_DOMAIN_ID is honoured. Needs a
    /// build with `--features ros2`.
    #[arg(long, value_name = "TOPIC")]
    ros2_odom: Option<String>,
    /// Publish odom -> camera on /tf (tf2_msgs/msg/TFMessage) per pose.
    #[arg(long)]
    ros2_tf: bool,
    /// Frame ids of the odometry and TF: ODOM,CHILD (with several cameras CHILD_NAME).
    #[arg(long, value_name = "ODOM,CHILD", default_value = "odom,camera", value_parser = vo_daemon::ros2::parse_frames)]
    ros2_frames: (String, String),
    /// Record every Odometry and TF message (ROS 2 CDR, ros2msg schemas) into this MCAP file;
    /// one that exists is kept and FILE.N.mcap started. Needs a build with `--features ros2`.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// With --mcap: also each posed frame, shrunk to at most 320 px on its longer side, as a
    /// JPEG sensor_msgs/msg/CompressedImage on /vo/image/compressed (/vo/NAME/image/compressed
    /// with several cameras), stamped as its pose.
    #[arg(long, requires = "mcap")]
    mcap_images: bool,
}

fn main() {
    // `vo-daemon stage ...` is `vo-stage ...` (not in --help): the daemon's fallback when the
    // vo-stage binary was not built next to it.
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == "stage") {
        args.remove(1);
        std::process::exit(vo_daemon::stages::main(args));
    }
    vo_io::logging::init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("vo-daemon: error: {e:#}");
        std::process::exit(1);
    }
}

fn cameras(a: &RunArgs) -> Result<Vec<Camera>> {
    if a.frame == vo_io::geometry::Axes::Ros && a.format == PoseFormat::Kitti {
        bail!("--frame ros is for --format tum: KITTI rows are in camera axes by definition");
    }
    if let (Some(dir), Some(out)) = (&a.camera_dir, &a.out) {
        return Ok(vec![
            Camera::new("default", dir, out, a.events.as_deref(), a.format).with_axes(a.frame),
        ]);
    }
    if a.camera_dir.is_some() {
        bail!("--camera-dir needs --out");
    }
    let out_dir = a.out_dir.as_ref().context("--camera needs --out-dir")?;
    std::fs::create_dir_all(out_dir).with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut cams: Vec<Camera> = Vec::new();
    for c in &a.cameras {
        let bytes = c.as_bytes();
        let eq = bytes
            .iter()
            .position(|b| *b == b'=')
            .context("--camera expects NAME=DIR")?;
        let name = std::str::from_utf8(&bytes[..eq]).context("--camera NAME must be UTF-8")?;
        check_camera_name(name)?;
        let dir = PathBuf::from(OsString::from_vec(bytes[eq + 1..].to_vec()));
        if cams.iter().any(|k| k.name == name) {
            bail!("camera {name} is given twice");
        }
        let out = out_dir.join(format!("{name}.txt"));
        let cam = Camera::new(name, &dir, &out, None, a.format).with_axes(a.frame);
        cams.push(match dir.to_str().and_then(vo_daemon::camera::Topic::parse) {
            Some(topic) => cam.from_topic(topic, &out_dir.join(format!("{name}.spool"))),
            None => cam.appearing(),
        });
    }
    Ok(cams)
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Run(a) => {
            let impls = Impls {
                decode: a.decode_impl.clone(),
                cnn: a.cnn_impl.clone(),
                lstm: a.lstm_impl.clone(),
            };
            supervisor::run(&RunOptions {
                cameras: cameras(&a)?,
                model: a.model.clone(),
                exit_after_idle: a.exit_after_idle.map(Duration::from_secs_f64),
                cnn_threads: a.cnn_threads.unwrap_or(a.threads).max(1),
                lstm_threads: a.lstm_threads.unwrap_or(a.threads).max(1),
                settle_ms: a.settle_ms,
                retry_ms: a.retry_ms,
                max_batch: a.max_batch,
                impls,
                start_timeout: Duration::from_secs_f64(a.start_timeout),
                metrics: a.metrics,
                view: a.view.target()?,
                ros2: vo_daemon::ros2::Ros2Options {
                    odom: a.ros2_odom.clone(),
                    tf: a.ros2_tf,
                    odom_frame: a.ros2_frames.0.clone(),
                    child_frame: a.ros2_frames.1.clone(),
                    mcap: a.mcap.clone(),
                    mcap_images: a.mcap_images,
                },
            })
        }
        Cmd::Swap {
            stage,
            implementation,
            out,
            no_wait,
        } => swap(stage, &implementation, out, no_wait),
        Cmd::Demo {
            out,
            model,
            frames,
            seed,
            rate,
            threads,
        } => demo(out, model, frames, seed, rate, threads),
        Cmd::Status { out, json } => status(out, json),
    }
}

fn swap(stage: Stage, implementation: &str, out: Option<PathBuf>, no_wait: bool) -> Result<()> {
    // Checked here too, so a bad request fails at once and the daemon never drains for it;
    // a path is sent as its canonical form, so `./x` means the client's `./x`.
    let implementation = &Impls::default()
        .with(stage, implementation)
        .map_err(anyhow::Error::msg)?
        .name(stage);
    let rt = RuntimeDir::open()?;
    let (dir, st) = control::find(&rt, out.as_deref())?;
    if !st.running {
        bail!(
            "no daemon is running for {} (the last one, pid {}, has exited)",
            outs(&st),
            st.pid
        );
    }
    let id = dir.submit(&SwapRequest {
        stage,
        implementation: implementation.to_owned(),
    })?;
    if no_wait {
        println!("asked the daemon (pid {}) to swap {stage} to {implementation}", st.pid);
        return Ok(());
    }
    let o = control::await_outcome(&dir, &id, Duration::from_secs(600))?;
    match o.error {
        None => {
            println!("{stage} now runs {implementation} (daemon pid {})", st.pid);
            Ok(())
        }
        Some(e) => bail!("swap refused or failed: {e}"),
    }
}

fn outs(st: &vo_daemon::records::Status) -> String {
    st.cameras.iter().map(|c| c.out.as_str()).collect::<Vec<_>>().join(", ")
}

fn status(out: Option<PathBuf>, json: bool) -> Result<()> {
    // `vo-daemon status | head` ends quietly, as other tools do, instead of panicking.
    // SAFETY: restoring the default action of one signal before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let rt = RuntimeDir::open()?;
    let (_, st) = control::find(&rt, out.as_deref())?;
    if json {
        println!("{}", serde_json::to_string_pretty(&st)?);
        return Ok(());
    }
    println!(
        "daemon pid {} ({}), restarts {}, swaps {}",
        st.pid,
        if st.running { "running" } else { "exited" },
        st.restarts,
        st.swaps.len()
    );
    for c in &st.cameras {
        println!(
            "  camera {} {} -> {}\n    written {}  errors {}  {:.2} frames/s  files {}  lag {} files  latency p50 {:.1} ms p99 {:.1} ms{}",
            c.name,
            c.camera_dir,
            c.out,
            c.frames_written,
            c.errors,
            c.frames_per_s,
            c.files_in_camera_dir,
            c.lag_files,
            c.latency_ms_p50,
            c.latency_ms_p99,
            if c.stalled_s > 0.0 {
                format!("  STALLED {:.0} s", c.stalled_s)
            } else {
                String::new()
            }
        );
    }
    println!(
        "  {:<8} {:>7} {:<12} {:<9} {:>10} {:>10} {:>10}",
        "stage", "pid", "impl", "state", "frames/s", "p50 ms", "p99 ms"
    );
    for s in &st.stages {
        println!(
            "  {:<8} {:>7} {:<12} {:<9} {:>10.2} {:>10.2} {:>10.2}",
            s.stage.to_string(),
            s.pid,
            s.implementation,
            s.state,
            s.frames_per_s,
            s.latency_ms_p50,
            s.latency_ms_p99
        );
    }
    Ok(())
}

/// Without the `demo` feature (a deployed daemon) the subcommand says how to get it.
#[cfg(not(feature = "demo"))]
fn demo(_: PathBuf, _: Option<PathBuf>, _: usize, _: u64, _: f64, _: usize) -> Result<()> {
    anyhow::bail!("this vo-daemon was built without the demo (build it with `--features demo`, the default)")
}

#[cfg(feature = "demo")]
fn demo(out: PathBuf, model: Option<PathBuf>, frames: usize, seed: u64, rate: f64, threads: usize) -> Result<()> {
    use std::io::IsTerminal;
    let r = vo_daemon::demo::run(&vo_daemon::demo::DemoOptions {
        out: out.clone(),
        model: model.unwrap_or_else(vo_daemon::demo::default_model),
        frames,
        seed,
        rate_hz: rate,
        threads,
        progress: std::io::stderr().is_terminal(),
    })?;
    println!(
        "DeepVO demo: {} frames, {:.0} m of unseen synthetic drive (seed {seed}), {:.0} s",
        r.frames, r.path_length_m, r.seconds
    );
    match (r.t_rel_pct, r.r_rel_deg_per_100m) {
        (Some(t), Some(rr)) => {
            println!("  t_rel      {t:.2} %  (KITTI metric, segments of 100..800 m)");
            println!("  r_rel      {rr:.2} deg/100m");
        }
        _ => println!("  t_rel      n/a (the drive is shorter than the metric's 100 m segments)"),
    }
    println!("  ATE rmse   {:.2} m (no alignment)", r.ate_rmse_m);
    let [p50, p99, max] = r.arrival_to_pose_ms;
    println!("  latency    file in camera folder -> pose written: p50 {p50:.0} ms, p99 {p99:.0} ms, max {max:.0} ms");
    println!("outputs in {}:", out.display());
    for p in &r.outputs {
        println!("  {}", p.display());
    }
    Ok(())
}
