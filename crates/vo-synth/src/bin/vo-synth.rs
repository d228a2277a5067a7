//! `vo-synth`: render a synthetic drive as a KITTI-like sequence directory.

use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;
use vo_synth::{Drive, Looks, OpenSides, Scenery, SynthConfig};

/// Render a synthetic drive (camera on a car through a procedural city) into DIR:
/// image_2/000000.png..., poses.txt (KITTI, first pose identity), times.txt (10 Hz), calib.txt.
/// The camera has KITTI's intrinsics scaled to the image size. With --poses the car follows a
/// given trajectory (e.g. a KITTI ground truth) on a road laid through the city.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Args {
    /// Output sequence directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Number of frames (10 per second of driving).
    #[arg(long)]
    frames: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 192)]
    height: u32,
    /// Seed: each seed is a different city and path.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Render threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Drive along these poses (KITTI rows, 10 Hz), rows --start .. --start + --frames; the
    /// path is flattened onto the ground and the poses written are the ones rendered.
    #[arg(long, value_name = "FILE")]
    poses: Option<PathBuf>,
    /// First row of --poses.
    #[arg(long, default_value_t = 0, requires = "poses")]
    start: usize,
    /// Every Nth row of --poses: the same road driven N times as fast (speed augmentation).
    #[arg(long, default_value_t = 1, requires = "poses", value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
    /// With --poses: nothing stands within this many metres beyond the left sidewalk (a field,
    /// a car park), so the two sides of the road are unlike, as in many real streets.
    #[arg(long, default_value_t = 0.0, value_name = "METRES", requires = "poses")]
    open_left: f64,
    /// Drive this many metres right of the road's centre line (KITTI's car keeps to the right
    /// lane, about 2-4 m; negative: left of it). At most 4 with --poses, 3 in the grid (the
    /// parked cars).
    #[arg(long, default_value_t = 0.0, value_name = "METRES", allow_negative_numbers = true)]
    keep_right: f64,
    /// With --poses: nothing stands within this many metres beyond the right sidewalk.
    #[arg(long, default_value_t = 0.0, value_name = "METRES", requires = "poses")]
    open_right: f64,
    /// Trees along the streets and in the parks, and finer grass: foliage, as real streets
    /// have (the plain city has none).
    #[arg(long)]
    trees: bool,
    /// Every wall, car and patch of ground its own random texture (scale, contrast, two-tone
    /// blotches, courses), where the plain city has one weak grain: texture variety.
    #[arg(long)]
    textures: bool,
    /// Grayscale frames (R = G = B), as KITTI's odometry cameras give.
    #[arg(long)]
    grayscale: bool,
    /// Randomised looks drawn from this seed: exposure gain, gamma, sensor noise.
    #[arg(long, value_name = "SEED")]
    looks: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> Result<()> {
    vo_io::logging::init();
    let args = Args::parse();
    let cfg = SynthConfig {
        width: args.width,
        height: args.height,
        frames: args.frames,
        seed: args.seed,
    };
    let start = Instant::now();
    let drive = match &args.poses {
        None => Drive::generate_in(cfg, scenery(&args, OpenSides::default())).context("cannot generate the drive")?,
        Some(file) => along(&args, cfg, file)?,
    };
    let drive = match (args.looks, args.grayscale) {
        (Some(seed), g) => drive.with_looks(Looks::random(seed, g)),
        (None, true) => drive.with_looks(Looks {
            grayscale: true,
            ..Looks::default()
        }),
        (None, false) => drive,
    };
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(cfg.frames as u64).with_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
                .expect("template"),
        )
    };
    drive
        .write_sequence(&args.out, threads, &|| bar.inc(1))
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let length: f64 = drive
        .poses
        .windows(2)
        .map(|w| vo_io::geometry::relative_pose(&w[0], &w[1]).translation_norm())
        .sum();
    tracing::info!(
        "wrote {} frames {}x{} (seed {}, {:.0} m driven) to {} in {:.2} s: {:.1} frames/s on {} threads",
        cfg.frames,
        cfg.width,
        cfg.height,
        cfg.seed,
        length,
        args.out.display(),
        secs,
        cfg.frames as f64 / secs,
        threads
    );
    Ok(())
}

fn scenery(args: &Args, open: OpenSides) -> Scenery {
    Scenery {
        open,
        trees: args.trees,
        textures: args.textures,
        keep_right: args.keep_right,
    }
}

/// The drive along rows `--start ..` (every `--every`th) of a KITTI pose file.
fn along(args: &Args, cfg: SynthConfig, file: &std::path::Path) -> Result<Drive> {
    let all = vo_io::poses::read_kitti(file)?.poses;
    let every = args.every as usize;
    let end = args.start + (cfg.frames.max(1) - 1) * every + 1;
    let rows: Vec<_> = all
        .get(args.start..end)
        .with_context(|| {
            format!(
                "{}: {} poses, rows {}..{end} asked for",
                file.display(),
                all.len(),
                args.start
            )
        })?
        .iter()
        .step_by(every)
        .copied()
        .collect();
    let open = OpenSides {
        left: args.open_left,
        right: args.open_right,
    };
    let mut d = Drive::along(cfg, &rows, scenery(args, open)).context("cannot generate the drive")?;
    d.motion = Some((file.to_owned(), args.start, every));
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--every 2` takes rows start, start + 2, ...: the same road at twice the speed; rows
    /// past the file's end are an error naming it.
    #[test]
    fn every_takes_every_nth_row() {
        let file = std::env::temp_dir().join(format!("vo-synth-every-{}.txt", std::process::id()));
        // Row i: straight ahead, i² metres along z.
        let rows: String = (0..9).map(|i| format!("1 0 0 0 0 1 0 0 0 0 1 {}\n", i * i)).collect();
        std::fs::write(&file, rows).unwrap();
        let args = |frames: &str| {
            let f = file.to_str().unwrap();
            Args::parse_from([
                "vo-synth", "--out", "x", "--frames", frames, "--poses", f, "--start", "1", "--every", "2",
            ])
        };
        let a = args("4");
        let cfg = SynthConfig {
            width: 64,
            height: 32,
            frames: 4,
            seed: 1,
        };
        let d = along(&a, cfg, &file).unwrap();
        let z: Vec<f64> = d.poses.iter().map(|p| p.t[2]).collect();
        assert_eq!(z, [0.0, 8.0, 24.0, 48.0], "rows 1, 3, 5, 7 relative to row 1");
        let Err(err) = along(&args("5"), SynthConfig { frames: 5, ..cfg }, &file) else {
            panic!("rows past the end were taken");
        };
        assert!(format!("{err:#}").contains("9 poses, rows 1..10"), "{err:#}");
        std::fs::remove_file(&file).unwrap();
    }
}
