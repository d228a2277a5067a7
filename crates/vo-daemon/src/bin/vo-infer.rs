//! `vo-infer`: the in-process reference path. Runs a whole image folder through DeepVO with
//! the LSTM state carried across the sequence, writes absolute poses (KITTI, first = identity)
//! and, optionally, the raw 6-vector per step.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::Instant;
use vo_daemon::engine::{DeepVo, Stream};
use vo_io::Se3;
use vo_io::geometry::PoseVector;
use vo_io::poses::format_kitti_row;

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
}

fn main() {
    vo_io::logging::init();
    if let Err(e) = run(Args::parse()) {
        eprintln!("vo-infer: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let images = vo_io::dataset::list_images(&args.images)?;
    if images.is_empty() {
        bail!("{}: no PNG or JPEG images", args.images.display());
    }
    let model = DeepVo::load(&args.model)?;
    let mut decoder = model.decoder()?;
    let mut stream = Stream::new(&model, args.threads.max(1));
    let mut frame = vec![0.0f32; model.frame_size()?.frame_len()];
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(images.len() as u64).with_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
                .expect("template"),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let start = Instant::now();
    let mut pose = Se3::IDENTITY;
    let mut traj = String::new();
    let mut rel = String::new();
    traj.push_str(&format_kitti_row(&pose));
    traj.push('\n');
    for (k, path) in images.iter().enumerate() {
        decoder.decode_file(path, &mut frame)?;
        if let Some(v) = stream
            .push(&frame)
            .with_context(|| format!("frame {k} ({})", path.display()))?
        {
            let row: Vec<String> = v.iter().map(|x| x.to_string()).collect();
            rel.push_str(&row.join(" "));
            rel.push('\n');
            pose = pose.compose(&PoseVector::from_f32(&v).to_se3());
            traj.push_str(&format_kitti_row(&pose));
            traj.push('\n');
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let write = |p: &PathBuf, text: &str| -> Result<()> {
        let mut f = std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?;
        f.write_all(text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))
    };
    write(&args.out, &traj)?;
    if let Some(r) = &args.relative {
        write(r, &rel)?;
    }
    let secs = start.elapsed().as_secs_f64();
    tracing::info!(
        "{} frames in {:.1} s ({:.2} frames/s, {} threads) -> {}",
        images.len(),
        secs,
        images.len() as f64 / secs,
        args.threads,
        args.out.display()
    );
    Ok(())
}
