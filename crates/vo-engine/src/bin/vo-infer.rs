//! `vo-infer`: the in-process reference path. Runs a whole image folder through DeepVO with
//! the LSTM state carried across the sequence, writes absolute poses (KITTI, first = identity)
//! and, optionally, the raw 6-vector per step.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vo_engine::offline::{Offline, infer};
use vo_engine::{CnnImpl, DeepVo, LstmImpl};

/// Estimate a trajectory from an image folder with a DeepVO model.
///
/// Output: `--out` has one KITTI row per image (camera-to-world of the first camera, first row
/// identity). `--relative` has one line per step k ≥ 1: `rx ry rz tx ty tz`, the motion of
/// frame k in the camera frame of k-1 (radians, metres; R = Rz·Ry·Rx) as the network emits it.
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// Model directory (config.json + model.safetensors).
    #[arg(long)]
    model: PathBuf,
    /// Image folder; natural sort order of the names is the frame order.
    #[arg(long)]
    images: PathBuf,
    /// Trajectory to write (KITTI format).
    #[arg(long)]
    out: PathBuf,
    /// Also write the raw network output, 6 floats per step.
    #[arg(long)]
    relative: Option<PathBuf>,
    /// Compute threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// CNN implementation.
    #[arg(long, default_value_t = CnnImpl::default(), long_help = CnnImpl::help())]
    cnn_impl: CnnImpl,
    /// LSTM implementation.
    #[arg(long, default_value_t = LstmImpl::default(), long_help = LstmImpl::help())]
    lstm_impl: LstmImpl,
    #[command(flatten)]
    view: vo_view::ViewArgs,
    /// Ground truth (KITTI rows) to show beside the estimate in the rerun view.
    #[arg(long, value_name = "POSES.txt")]
    view_gt: Option<PathBuf>,
}

fn main() {
    vo_io::logging::init();
    if let Err(e) = run(Args::parse()) {
        eprintln!("vo-infer: error: {e:#}");
        std::process::exit(1);
    }
}

fn write(p: &Path, text: &str) -> Result<()> {
    std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))
}

fn run(args: Args) -> Result<()> {
    let images = vo_io::dataset::list_images(&args.images)?;
    if images.is_empty() {
        bail!("{}: no PNG or JPEG images", args.images.display());
    }
    let model = DeepVo::load(&args.model)?;
    // Opened first: a bad address fails before the run, not after it.
    let viewer = match args.view.target()? {
        Some(t) => Some(vo_view::Viewer::open(&t, "vo-infer", Some(vo_view::FramePolicy::Wait))?),
        None if args.view_gt.is_some() => bail!("--view-gt needs --rerun or --rerun-connect"),
        None => None,
    };
    let gt = args
        .view_gt
        .as_deref()
        .map(vo_io::poses::read_kitti)
        .transpose()?
        .map(|k| k.poses);
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(images.len() as u64).with_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
                .expect("template"),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let start = Instant::now();
    let run = Offline {
        images: &images,
        threads: args.threads.max(1),
        cnn: args.cnn_impl,
        lstm: args.lstm_impl,
    };
    let out = infer(model, &run, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write(&args.out, &out.kitti_text())?;
    if let Some(r) = &args.relative {
        write(r, &out.relative_text())?;
    }
    let secs = start.elapsed().as_secs_f64();
    tracing::info!(
        "{} frames in {secs:.1} s ({:.2} frames/s, {} threads, cnn {}, lstm {}; {}) -> {}",
        images.len(),
        images.len() as f64 / secs,
        args.threads,
        args.cnn_impl,
        args.lstm_impl,
        out.profile.per_pair(),
        args.out.display()
    );
    if let Some(v) = viewer {
        view(v, &images, &out.poses, gt.as_deref())?;
    }
    Ok(())
}

/// The trajectory and the frames, frame by frame, as the run saw them.
fn view(viewer: vo_view::Viewer, images: &[PathBuf], poses: &[vo_io::Se3], gt: Option<&[vo_io::Se3]>) -> Result<()> {
    if let Some(g) = gt {
        viewer.reference("estimate", g)?;
    }
    for (i, (path, pose)) in images.iter().zip(poses).enumerate() {
        let at = vo_view::At::frame(i as u64);
        viewer.pose("estimate", at, pose)?;
        viewer.frame("estimate", at, path);
    }
    let target = viewer.target().to_string();
    viewer.finish()?;
    tracing::info!("{} poses logged to rerun: {target}", poses.len());
    Ok(())
}
