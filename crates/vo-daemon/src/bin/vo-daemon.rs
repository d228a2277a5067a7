//! `vo-daemon`: the streaming DeepVO pipeline on a camera directory.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;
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
    /// Process the images already in the camera directory, then new ones as they appear, until
    /// SIGINT/SIGTERM (drains what is in flight, exits 0) or --exit-after-idle.
    Run {
        /// Folder the camera writes into; natural sort order of names is capture order.
        #[arg(long)]
        camera_dir: PathBuf,
        #[arg(long)]
        model: PathBuf,
        /// Trajectory file (appended, flushed per pose).
        #[arg(long)]
        out: PathBuf,
        /// kitti | tum (TUM uses each file's modification time as its timestamp).
        #[arg(long, default_value = "kitti")]
        format: PoseFormat,
        /// JSON-lines event log: per frame timings, or the error of a bad file.
        #[arg(long)]
        events: Option<PathBuf>,
        /// Stop once nothing arrived for this many seconds and everything is written.
        #[arg(long)]
        exit_after_idle: Option<f64>,
        /// Compute threads of the CNN and LSTM stages.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// A file in place is complete once its size is stable this long (ms).
        #[arg(long, default_value_t = 100)]
        settle_ms: u64,
        /// Where `vo-daemon status` finds this run.
        #[arg(long)]
        status_file: Option<PathBuf>,
        /// CNN implementation: faer, faer-1t or an executable.
        #[arg(long, default_value = "faer")]
        cnn_impl: String,
        /// LSTM implementation: faer, faer-1t or an executable.
        #[arg(long, default_value = "faer")]
        lstm_impl: String,
        /// Most frames the LSTM computes together while files wait behind them (one pass
        /// over its weights per batch; the same numbers). 1 answers every frame at once, for
        /// the lowest latency when the camera outruns the CNN.
        #[arg(long, default_value_t = vo_daemon::contract::MAX_BATCH as u32, value_parser = clap::value_parser!(u32).range(1..=64))]
        max_batch: u32,
    },
    /// Swap a stage of the running daemon: it drains to a frame boundary, starts the new
    /// implementation, hands the LSTM state over and continues with no frame lost or repeated.
    /// NAME: faer (default kernels, --threads), faer-1t (one thread), or an executable path.
    Swap {
        /// decode | cnn | lstm
        stage: String,
        #[arg(long = "impl")]
        implementation: String,
        #[arg(long)]
        status_file: Option<PathBuf>,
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
        /// Drive seed; the bundled model was trained on seeds 1-12 and validated on 13.
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// Frames per second the camera writes (0: as fast as possible).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Compute threads of the CNN and LSTM stages.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// Per-stage frames/s, latency p50/p99, backlog and lag of the running (or last) daemon.
    Status {
        #[arg(long)]
        status_file: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

fn main() {
    // `vo-daemon stage ...` is `vo-stage ...` (not in --help): the daemon's fallback when the
    // vo-stage binary was not built next to it.
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == "stage") {
        args.remove(1);
        std::process::exit(vo_daemon::stage_cli::main(args));
    }
    vo_io::logging::init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("vo-daemon: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Run {
            camera_dir,
            model,
            out,
            format,
            events,
            exit_after_idle,
            threads,
            settle_ms,
            status_file,
            cnn_impl,
            lstm_impl,
            max_batch,
        } => {
            let events = events.unwrap_or_else(|| out.with_extension("events.jsonl"));
            supervisor::run(&RunOptions {
                camera_dir,
                model,
                out,
                format,
                events,
                status: status_file.unwrap_or_else(supervisor::default_status_path),
                exit_after_idle: exit_after_idle.map(Duration::from_secs_f64),
                threads,
                settle_ms,
                max_batch: max_batch as usize,
                impls: supervisor::Impls {
                    cnn: cnn_impl,
                    lstm: lstm_impl,
                    ..Default::default()
                },
            })
        }
        Cmd::Swap {
            stage,
            implementation,
            status_file,
        } => {
            let p = status_file.unwrap_or_else(supervisor::default_status_path);
            supervisor::request_swap(&p, &stage, &implementation)?;
            println!(
                "asked the daemon of {} to swap {stage} to {implementation}",
                p.display()
            );
            Ok(())
        }
        Cmd::Demo {
            out,
            model,
            frames,
            seed,
            rate,
            threads,
        } => {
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
            println!(
                "  latency    file in camera folder -> pose written: p50 {p50:.0} ms, p99 {p99:.0} ms, max {max:.0} ms (incl. the 100 ms settle wait)"
            );
            println!("outputs in {}:", out.display());
            for p in &r.outputs {
                println!("  {}", p.display());
            }
            Ok(())
        }
        Cmd::Status { status_file, json } => {
            let p = status_file.unwrap_or_else(supervisor::default_status_path);
            let text = std::fs::read_to_string(&p).with_context(|| format!("no daemon status at {}", p.display()))?;
            if json {
                println!("{text}");
                return Ok(());
            }
            let v: serde_json::Value = serde_json::from_str(&text)?;
            println!(
                "daemon pid {}  camera {}  -> {}\n  written {}  errors {}  files {}  lag {} files  latency p50 {:.1} ms p99 {:.1} ms",
                v["pid"],
                v["camera_dir"],
                v["out"],
                v["frames_written"],
                v["errors"],
                v["files_in_camera_dir"],
                v["lag_files"],
                v["end_to_end_latency_ms_p50"].as_f64().unwrap_or(0.0),
                v["end_to_end_latency_ms_p99"].as_f64().unwrap_or(0.0)
            );
            println!(
                "  {:<8} {:>7} {:>10} {:>10} {:>10}",
                "stage", "pid", "frames/s", "p50 ms", "p99 ms"
            );
            for s in v["stages"].as_array().into_iter().flatten() {
                println!(
                    "  {:<8} {:>7} {:>10.2} {:>10.2} {:>10.2}",
                    s["stage"].as_str().unwrap_or("?"),
                    s["pid"],
                    s["frames_per_s"].as_f64().unwrap_or(0.0),
                    s["latency_ms_p50"].as_f64().unwrap_or(0.0),
                    s["latency_ms_p99"].as_f64().unwrap_or(0.0)
                );
            }
            Ok(())
        }
    }
}
