//! `vo-daemon demo`: a synthetic drive the model never saw is rendered into a fresh camera
//! directory frame by frame, as a camera would write it, while the daemon (real stage
//! processes) turns it into poses; then the KITTI metrics against the drive's ground truth
//! and the plots.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vo_io::Se3;
use vo_io::model::ModelDir;
use vo_io::poses::{read_kitti, write_kitti};
use vo_synth::{Drive, SynthConfig, frame_name};

pub struct DemoOptions {
    pub out: PathBuf,
    pub model: PathBuf,
    pub frames: usize,
    pub seed: u64,
    /// Frames per second the "camera" writes; 0 writes as fast as it can.
    pub rate_hz: f64,
    pub threads: usize,
    /// Progress bar on a terminal.
    pub progress: bool,
}

/// What the demo measured (also written to `metrics.json`).
#[derive(Debug, serde::Serialize)]
pub struct DemoReport {
    pub frames: usize,
    pub path_length_m: f64,
    /// `None` when the drive is shorter than the metric's shortest segment (100 m).
    pub t_rel_pct: Option<f64>,
    pub r_rel_deg_per_100m: Option<f64>,
    pub ate_rmse_m: f64,
    /// From the file's rename into the camera folder to its pose written (ms): p50, p99, max.
    /// A complete PNG is taken at once (no settle wait: it ends with its IEND chunk).
    pub arrival_to_pose_ms: [f64; 3],
    pub seconds: f64,
    pub outputs: Vec<PathBuf>,
}

/// The bundled model: `models/deepvo-synth` under the current directory, else in the source
/// tree this binary was built from.
pub fn default_model() -> PathBuf {
    let rel = Path::new("models").join("deepvo-synth");
    if rel.join("config.json").exists() {
        return rel;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

const MARKER: &str = "vo-demo.json";

/// A fresh output folder: created, or emptied when an earlier demo made it (the daemon would
/// otherwise resume after that run's last pose). Anything else is refused, not deleted.
fn fresh_out(out: &Path) -> Result<()> {
    if out.exists() {
        let empty = std::fs::read_dir(out)
            .with_context(|| format!("cannot read {}", out.display()))?
            .next()
            .is_none();
        if !empty && !out.join(MARKER).exists() {
            bail!(
                "{} exists and was not made by vo-daemon demo; choose another --out",
                out.display()
            );
        }
        std::fs::remove_dir_all(out).with_context(|| format!("cannot clear {}", out.display()))?;
    }
    std::fs::create_dir_all(out.join("camera")).with_context(|| format!("cannot create {}", out.display()))
}

fn lines(p: &Path) -> usize {
    std::fs::read(p)
        .map(|b| b.iter().filter(|c| **c == b'\n').count())
        .unwrap_or(0)
}

struct Daemon(Child);

impl Drop for Daemon {
    /// On an early return: SIGTERM (the daemon drains and stops its stages), SIGKILL after 10 s.
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            // SAFETY: kill(2) on our own child's pid.
            unsafe {
                libc::kill(self.0.id() as i32, libc::SIGTERM);
            }
            let deadline = Instant::now() + Duration::from_secs(10);
            while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

pub fn run(opt: &DemoOptions) -> Result<DemoReport> {
    let t0 = Instant::now();
    let config = ModelDir::read_config(&opt.model)
        .with_context(|| format!("cannot load the demo model {}", opt.model.display()))?;
    if opt.frames < 2 {
        bail!("--frames must be at least 2");
    }
    fresh_out(&opt.out)?;
    std::fs::write(
        opt.out.join(MARKER),
        serde_json::to_string_pretty(&serde_json::json!({
            "model": opt.model, "frames": opt.frames, "seed": opt.seed, "rate_hz": opt.rate_hz,
        }))? + "\n",
    )?;
    // The camera's images are twice the model's input; the decoder resizes them, as it
    // would a real camera's.
    let (w, h) = (2 * config.width as u32, 2 * config.height as u32);
    let drive = Drive::generate(SynthConfig {
        width: w,
        height: h,
        frames: opt.frames,
        seed: opt.seed,
    })?;
    let gt_path = opt.out.join("ground_truth.txt");
    write_kitti(&gt_path, &drive.poses)?;
    let traj = opt.out.join("trajectory.txt");
    let mut daemon = start_daemon(opt, &traj)?;
    let bar = if opt.progress {
        indicatif::ProgressBar::new(opt.frames as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:<34} {bar:30} {pos}/{len} poses, eta {eta}").expect("template"),
    );
    tracing::info!(
        "rendering drive seed {} ({} frames {w}x{h}) into {} at {} Hz",
        opt.seed,
        opt.frames,
        opt.out.join("camera").display(),
        opt.rate_hz
    );
    let arrived_ns = feed_camera(opt, &drive, &mut daemon, &traj, &bar)?;
    bar.set_message("camera done, daemon finishing".to_string());
    wait_for_poses(opt, &mut daemon, &traj, &bar)?;
    bar.finish_and_clear();
    // SIGTERM: the daemon drains (nothing is in flight now) and exits 0.
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(daemon.0.id() as i32, libc::SIGTERM);
    }
    let st = daemon.0.wait()?;
    if !st.success() {
        bail!(
            "the daemon exited with {st}; see {}",
            opt.out.join("daemon.log").display()
        );
    }
    let latency = arrival_to_pose(&traj.with_extension("events.jsonl"), &arrived_ns)?;
    evaluate(opt, &drive.poses, &gt_path, &traj, latency, t0)
}

/// `vo-daemon run` on the demo's camera folder, its log in `daemon.log`.
fn start_daemon(opt: &DemoOptions, traj: &Path) -> Result<Daemon> {
    let log = std::fs::File::create(opt.out.join("daemon.log"))?;
    let exe = std::env::current_exe().context("cannot find the vo-daemon executable")?;
    Ok(Daemon(
        Command::new(exe)
            .args(["run", "--camera-dir"])
            .arg(opt.out.join("camera"))
            .arg("--model")
            .arg(&opt.model)
            .arg("--out")
            .arg(traj)
            .args(["--threads", &opt.threads.to_string()])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .context("cannot start vo-daemon run")?,
    ))
}

fn check_alive(opt: &DemoOptions, d: &mut Daemon) -> Result<()> {
    if let Some(st) = d.0.try_wait()? {
        bail!(
            "the daemon exited early ({st}); see {}",
            opt.out.join("daemon.log").display()
        );
    }
    Ok(())
}

/// The camera: each frame written and renamed into the folder at `rate_hz`; returns when
/// each one arrived (ns since the epoch).
fn feed_camera(
    opt: &DemoOptions,
    drive: &Drive,
    daemon: &mut Daemon,
    traj: &Path,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<u64>> {
    let cam = opt.out.join("camera");
    let mut buf = Vec::new();
    let mut arrived_ns = Vec::with_capacity(opt.frames);
    let start = Instant::now();
    for k in 0..opt.frames {
        if opt.rate_hz > 0.0 {
            let due = start + Duration::from_secs_f64(k as f64 / opt.rate_hz);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        // Write-then-rename, as cameras and rsync do: the daemon never sees half a file.
        let tmp = opt.out.join("frame.png.part");
        drive.write_png(k, &tmp, &mut buf)?;
        std::fs::rename(&tmp, cam.join(frame_name(k)))?;
        arrived_ns.push(unix_ns());
        check_alive(opt, daemon)?;
        bar.set_message(format!("camera wrote frame {}", k + 1));
        bar.set_position(lines(traj) as u64);
    }
    Ok(arrived_ns)
}

fn wait_for_poses(opt: &DemoOptions, daemon: &mut Daemon, traj: &Path, bar: &indicatif::ProgressBar) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(120);
    while lines(traj) < opt.frames {
        check_alive(opt, daemon)?;
        if Instant::now() > deadline {
            bail!(
                "the daemon wrote {} of {} poses within 2 minutes",
                lines(traj),
                opt.frames
            );
        }
        bar.set_position(lines(traj) as u64);
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// p50, p99 and max of (pose written − file renamed into place), from the event log.
fn arrival_to_pose(events: &Path, arrived_ns: &[u64]) -> Result<[f64; 3]> {
    let mut ms: Vec<f64> = crate::records::read_events(events)?
        .iter()
        .filter_map(|e| Some((e.pose()?.written_ns, *arrived_ns.get(e.frame as usize)?)))
        .map(|(w, a)| w.saturating_sub(a) as f64 / 1e6)
        .collect();
    if ms.is_empty() {
        bail!("{}: no timed events", events.display());
    }
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    Ok([q(0.5), q(0.99), ms[ms.len() - 1]])
}

fn evaluate(
    opt: &DemoOptions,
    gt: &[Se3],
    gt_path: &Path,
    traj: &Path,
    arrival_to_pose_ms: [f64; 3],
    t0: Instant,
) -> Result<DemoReport> {
    let est = read_kitti(traj)?.poses;
    let ate = vo_eval::ape::ape(gt, &est, vo_eval::align::Alignment::None)?.stats.rmse;
    let mut outputs = vec![traj.to_owned(), gt_path.to_owned()];
    outputs.extend(vo_eval::plot::trajectory(
        &opt.out.join("trajectory"),
        &format!("vo-daemon demo: unseen synthetic drive (seed {})", opt.seed),
        gt,
        &[("DeepVO (bundled model)", &est)],
    )?);
    let (t_rel, r_rel, length) = match vo_eval::kitti::evaluate(gt, &est, gt_path) {
        Ok(r) => {
            outputs.extend(vo_eval::plot::error_vs_length(
                &opt.out.join("error_vs_length"),
                &[("DeepVO", &r)],
            )?);
            (Some(r.t_rel_pct), Some(r.r_rel_deg_per_100m), r.path_length_m)
        }
        Err(vo_eval::Error::NoSegments { .. }) => (None, None, vo_eval::baselines::distance(gt)),
        Err(e) => return Err(e.into()),
    };
    let report = DemoReport {
        frames: est.len(),
        path_length_m: length,
        t_rel_pct: t_rel,
        r_rel_deg_per_100m: r_rel,
        ate_rmse_m: ate,
        arrival_to_pose_ms,
        seconds: t0.elapsed().as_secs_f64(),
        outputs,
    };
    let m = opt.out.join("metrics.json");
    std::fs::write(&m, serde_json::to_string_pretty(&report)? + "\n")?;
    Ok(report)
}
