//! `vo-eval`: KITTI odometry metrics (devkit semantics), APE/RPE (evo semantics), tables, plots.

mod tables;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use tables::{cmd_baselines, cmd_table};
use vo_eval::align::{Alignment, align};
use vo_eval::ape::ape;
use vo_eval::kitti::{self, KittiResult};
use vo_eval::rpe::{DeltaUnit, RpePart, rpe};
use vo_eval::trajectory::{Trajectory, load_pair, pair_kitti};
use vo_eval::{ErrorStats, plot};
use vo_io::poses::PoseFormat;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Evaluate visual-odometry trajectories: KITTI t_rel/r_rel, APE, RPE, tables, plots"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// KITTI odometry metric (t_rel %, r_rel deg/100 m over 100..800 m) plus ATE, on KITTI files.
    Kitti {
        /// Ground truth, KITTI format (12 values a row, or 13 with a frame index).
        #[arg(long)]
        gt: PathBuf,
        /// Estimate, KITTI format.
        #[arg(long)]
        est: PathBuf,
        /// Align the estimate before evaluating (the devkit aligns nothing).
        #[arg(long, default_value = "none")]
        align: Alignment,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Write trajectory and error plots (PNG + SVG) into this folder.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// f64 arithmetic and an angle exact near zero, instead of the devkit's f32 errors and
        /// acosf (the default, which equals the devkit and published tables digit for digit).
        #[arg(long)]
        precise: bool,
        /// The estimate (as evaluated, aligned if asked) next to the ground truth in rerun.
        #[command(flatten)]
        view: vo_view::ViewArgs,
    },
    /// Absolute pose error (translation, metres), as evo_ape.
    Ape {
        #[command(flatten)]
        pair: PairArgs,
    },
    /// Relative pose error over a delta in frames or metres, as evo_rpe.
    Rpe {
        #[command(flatten)]
        pair: PairArgs,
        #[arg(long, default_value_t = 1.0)]
        delta: f64,
        /// frames | m
        #[arg(long, default_value = "frames")]
        delta_unit: DeltaUnit,
        /// Rotation error in degrees instead of translation in metres.
        #[arg(long)]
        rotation: bool,
    },
    /// A short real clip: each estimate's distance travelled and APE (none and Sim(3)) beside
    /// the ground truth's and two image-blind baselines (standing still; straight ahead at the
    /// true mean speed). Trajectories in KITTI format, row k = frame k.
    Baselines {
        /// Ground truth; only its first rows are used when the estimates are shorter.
        #[arg(long)]
        gt: PathBuf,
        /// Estimates as NAME=FILE (repeated or comma-separated); a bare FILE is named by it.
        #[arg(long, value_delimiter = ',', required = true)]
        est: Vec<String>,
        #[arg(long)]
        json: bool,
    },
    /// Markdown table like DeepVO's Table II: t_rel / r_rel per sequence, then the mean.
    Table {
        /// Folder with ground truth NN.txt files.
        #[arg(long)]
        gt_dir: PathBuf,
        /// Folders with estimates NN.txt (comma-separated or repeated); column name = folder name.
        #[arg(long, value_delimiter = ',', required = true)]
        est_dir: Vec<PathBuf>,
        /// Sequences, e.g. 03,04,05,06,07,10.
        #[arg(long, value_delimiter = ',', required = true)]
        seqs: Vec<String>,
        #[arg(long, default_value = "none")]
        align: Alignment,
        #[arg(long)]
        json: bool,
        /// See `kitti --precise`.
        #[arg(long)]
        precise: bool,
    },
}

fn arithmetic(precise: bool) -> kitti::Arithmetic {
    if precise {
        kitti::Arithmetic::Precise
    } else {
        kitti::Arithmetic::Devkit
    }
}

/// The two trajectories of `ape` and `rpe` and how to pair and align them.
#[derive(clap::Args, Debug)]
struct PairArgs {
    /// kitti | tum
    #[arg(long, default_value = "kitti")]
    format: PoseFormat,
    #[arg(long)]
    gt: PathBuf,
    #[arg(long)]
    est: PathBuf,
    /// none | scale | se3 | sim3 (Umeyama on positions).
    #[arg(long, default_value = "none")]
    align: Alignment,
    /// TUM association: largest timestamp difference (s).
    #[arg(long, default_value_t = 0.01)]
    t_max_diff: f64,
    #[arg(long)]
    json: bool,
}

impl PairArgs {
    /// The ground truth and estimate, paired (KITTI by row, TUM by timestamp).
    fn load(&self) -> Result<vo_eval::trajectory::Pairing> {
        Ok(load_pair(&self.gt, &self.est, self.format, self.t_max_diff)?)
    }
}

fn main() {
    vo_io::logging::init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("vo-eval: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Kitti {
            gt,
            est,
            align: mode,
            json,
            plot: plot_dir,
            precise,
            view,
        } => {
            let viewer = view
                .target()?
                .map(|t| vo_view::Viewer::open(&t, "vo-eval", None))
                .transpose()?;
            cmd_kitti(&gt, &est, mode, arithmetic(precise), json, plot_dir.as_deref(), viewer)
        }
        Cmd::Ape { pair: args } => {
            let (pair, mode, json) = (args.load()?, args.align, args.json);
            let a = ape(&pair.gt, &pair.est, mode)?;
            print_stats(
                &format!("APE translation [m], alignment {mode}, {} poses", pair.gt.len()),
                &a.stats,
                json,
                &[
                    ("alignment", serde_json::json!(mode)),
                    ("scale", serde_json::json!(a.transform.s)),
                ],
            );
            Ok(())
        }
        Cmd::Rpe {
            pair: args,
            delta,
            delta_unit,
            rotation,
        } => {
            let (pair, mode, json) = (args.load()?, args.align, args.json);
            let (est_aligned, _) = align(&pair.gt, &pair.est, mode)?;
            let part = if rotation {
                RpePart::Rotation
            } else {
                RpePart::Translation
            };
            let (stats, _) = rpe(&pair.gt, &est_aligned, delta, delta_unit, part)?;
            let unit = if rotation { "deg" } else { "m" };
            let du = match delta_unit {
                DeltaUnit::Frames => "frames",
                DeltaUnit::Meters => "m",
            };
            print_stats(
                &format!("RPE {part:?} [{unit}], delta {delta} {du}, {} pairs", stats.count),
                &stats,
                json,
                &[
                    ("delta", serde_json::json!(delta)),
                    ("delta_unit", serde_json::json!(delta_unit)),
                    ("part", serde_json::json!(part)),
                ],
            );
            Ok(())
        }
        Cmd::Baselines { gt, est, json } => cmd_baselines(&gt, &est, json),
        Cmd::Table {
            gt_dir,
            est_dir,
            seqs,
            align: mode,
            json,
            precise,
        } => cmd_table(&gt_dir, &est_dir, &seqs, mode, arithmetic(precise), json),
    }
}

fn print_stats(title: &str, s: &ErrorStats, json: bool, extra: &[(&str, serde_json::Value)]) {
    if json {
        let mut v = serde_json::to_value(s).expect("stats serialise");
        for (k, x) in extra {
            v[*k] = x.clone();
        }
        println!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        println!("{title}");
        for (k, x) in [
            ("rmse", s.rmse),
            ("mean", s.mean),
            ("median", s.median),
            ("std", s.std),
            ("min", s.min),
            ("max", s.max),
            ("sse", s.sse),
        ] {
            println!("  {k:>7}  {x:.6}");
        }
    }
}

/// Loads and pairs a KITTI GT/estimate and evaluates the segment metric after alignment.
fn evaluate_files(
    gt: &Path,
    est: &Path,
    mode: Alignment,
    arith: kitti::Arithmetic,
) -> Result<(KittiResult, f64, Vec<vo_io::Se3>, Vec<vo_io::Se3>)> {
    let g = Trajectory::load(gt, PoseFormat::Kitti)?;
    let e = Trajectory::load(est, PoseFormat::Kitti)?;
    let pair = pair_kitti(&g, &e)?;
    let (aligned, _) = align(&pair.gt, &pair.est, mode)?;
    let r =
        kitti::evaluate_with(&pair.gt, &aligned, gt, arith).with_context(|| format!("evaluating {}", est.display()))?;
    let ate = ape(&pair.gt, &aligned, Alignment::None)?.stats.rmse;
    Ok((r, ate, pair.gt, aligned))
}

fn cmd_kitti(
    gt: &Path,
    est: &Path,
    mode: Alignment,
    arith: kitti::Arithmetic,
    json: bool,
    plot_dir: Option<&Path>,
    viewer: Option<vo_view::Viewer>,
) -> Result<()> {
    let (r, ate, g, e) = evaluate_files(gt, est, mode, arith)?;
    if let Some(v) = viewer {
        log_view(v, est, &g, &e)?;
    }
    let mut written = Vec::new();
    if let Some(dir) = plot_dir {
        let name = est
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "estimate".into());
        let title = format!(
            "{name}: t_rel {:.2} %, r_rel {:.2} deg/100m",
            r.t_rel_pct, r.r_rel_deg_per_100m
        );
        written.extend(plot::trajectory(&dir.join("trajectory"), &title, &g, &[(&name, &e)])?);
        written.extend(plot::error_vs_length(&dir.join("error_vs_length"), &[(&name, &r)])?);
        written.extend(plot::error_vs_speed(&dir.join("error_vs_speed"), &[(&name, &r)])?);
    }
    if json {
        let mut v = serde_json::to_value(&r)?;
        v["ate_rmse_m"] = serde_json::json!(ate);
        v["alignment"] = serde_json::json!(mode);
        v["plots"] = serde_json::json!(written);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "KITTI odometry metric ({} frames, {:.1} m, alignment {mode}, {} arithmetic)",
            r.frames,
            r.path_length_m,
            match r.arithmetic {
                kitti::Arithmetic::Devkit => "the devkit's",
                kitti::Arithmetic::Precise => "precise",
            }
        );
        println!("  t_rel      {:.4} %", r.t_rel_pct);
        println!("  r_rel      {:.4} deg/100m", r.r_rel_deg_per_100m);
        println!("  segments   {}", r.segments);
        println!("  ATE rmse   {ate:.4} m");
        println!(
            "  by length:  {:>6} {:>9} {:>13} {:>6}",
            "m", "t_rel %", "r_rel deg/100m", "n"
        );
        for b in &r.by_length {
            println!(
                "              {:>6.0} {:>9.4} {:>13.4} {:>6}",
                b.at, b.t_rel_pct, b.r_rel_deg_per_100m, b.segments
            );
        }
        for p in &written {
            println!("  wrote {}", p.display());
        }
    }
    Ok(())
}

/// Ground truth as one static line, the estimate frame by frame (so the timeline plays it).
fn log_view(viewer: vo_view::Viewer, est: &Path, g: &[vo_io::Se3], e: &[vo_io::Se3]) -> Result<()> {
    let stream = est
        .file_stem()
        .map_or_else(|| "estimate".into(), |s| s.to_string_lossy().into_owned());
    viewer.reference(&stream, g)?;
    for (i, p) in e.iter().enumerate() {
        viewer.pose(&stream, vo_view::At::frame(i as u64), p)?;
    }
    let target = viewer.target().to_string();
    viewer.finish()?;
    tracing::info!("{} poses and the ground truth logged to rerun: {target}", e.len());
    Ok(())
}
