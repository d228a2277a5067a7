//! Agreement with `evo` (its Python API, run as an independent oracle) on real trajectories:
//! APE with no, SE(3) and Sim(3) alignment, RPE over 1 frame (translation and rotation) and
//! over a path distance, to 1e-6 relative. Skips with a reason when the data or evo is absent.

use std::path::{Path, PathBuf};
use std::process::Command;
use vo_eval::ErrorStats;
use vo_eval::align::Alignment;
use vo_eval::ape::ape;
use vo_eval::rpe::{DeltaUnit, RpePart, rpe};
use vo_eval::trajectory::load_pair;
use vo_io::poses::PoseFormat;

fn trajectories() -> Option<PathBuf> {
    let p = vo_tests::shared_data("evo_agreement")?.join("trajectories");
    if p.is_dir() {
        Some(p)
    } else {
        vo_tests::skip("evo_agreement", &format!("{} is absent", p.display()));
        None
    }
}

fn close(ours: f64, theirs: f64) -> bool {
    (ours - theirs).abs() <= 1e-6 * theirs.abs().max(1e-12) || (ours - theirs).abs() < 1e-12
}

fn compare(label: &str, ours: &ErrorStats, evo: &serde_json::Value) {
    for (k, v) in [
        ("rmse", ours.rmse),
        ("mean", ours.mean),
        ("median", ours.median),
        ("std", ours.std),
        ("min", ours.min),
        ("max", ours.max),
        ("sse", ours.sse),
    ] {
        let e = evo[k].as_f64().unwrap_or_else(|| panic!("{label}: evo has no {k}"));
        println!(
            "{label:>28} {k:>6}: ours {v:.12e}  evo {e:.12e}  rel {:.1e}",
            ((v - e) / e).abs()
        );
        assert!(close(v, e), "{label} {k}: ours {v} vs evo {e}");
    }
}

fn check(format: PoseFormat, gt: &Path, est: &Path, delta_m: f64) {
    let Some(py) = vo_tests::python_with("evo_agreement", "evo") else {
        return;
    };
    let fmt = match format {
        PoseFormat::Kitti => "kitti",
        PoseFormat::Tum => "tum",
    };
    let out = Command::new(&py)
        .arg(vo_tests::root().join("tools/oracles/evo_metrics.py"))
        .args([fmt, gt.to_str().unwrap(), est.to_str().unwrap(), &delta_m.to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "evo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let evo: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pair = load_pair(gt, est, format, 0.01).unwrap();
    assert_eq!(
        pair.gt.len() as u64,
        evo["poses"].as_u64().unwrap(),
        "association differs"
    );
    let name = est.file_name().unwrap().to_string_lossy().into_owned();
    for (key, mode) in [
        ("ape_none", Alignment::None),
        ("ape_se3", Alignment::Se3),
        ("ape_sim3", Alignment::Sim3),
    ] {
        compare(
            &format!("{name} {key}"),
            &ape(&pair.gt, &pair.est, mode).unwrap().stats,
            &evo[key],
        );
    }
    let (t, _) = rpe(&pair.gt, &pair.est, 1.0, DeltaUnit::Frames, RpePart::Translation).unwrap();
    compare(&format!("{name} rpe_t_1f"), &t, &evo["rpe_t_1f"]);
    let (r, _) = rpe(&pair.gt, &pair.est, 1.0, DeltaUnit::Frames, RpePart::Rotation).unwrap();
    compare(&format!("{name} rpe_r_1f"), &r, &evo["rpe_r_1f"]);
    let (m, _) = rpe(&pair.gt, &pair.est, delta_m, DeltaUnit::Meters, RpePart::Translation).unwrap();
    compare(&format!("{name} rpe_t_{delta_m}m"), &m, &evo["rpe_t_m"]);
}

#[test]
fn kitti_00_orb() {
    let Some(t) = trajectories() else { return };
    check(
        PoseFormat::Kitti,
        &t.join("KITTI_00_gt.txt"),
        &t.join("KITTI_00_ORB.txt"),
        10.0,
    );
}

#[test]
fn kitti_00_sptam() {
    let Some(t) = trajectories() else { return };
    check(
        PoseFormat::Kitti,
        &t.join("KITTI_00_gt.txt"),
        &t.join("KITTI_00_SPTAM.txt"),
        10.0,
    );
}

#[test]
fn tum_fr1_xyz() {
    let Some(t) = trajectories() else { return };
    check(
        PoseFormat::Tum,
        &t.join("freiburg1_xyz-groundtruth.txt"),
        &t.join("freiburg1_xyz-rgbdslam.txt"),
        0.2,
    );
}

#[test]
fn tum_fr2_desk() {
    let Some(t) = trajectories() else { return };
    check(
        PoseFormat::Tum,
        &t.join("fr2_desk_groundtruth.txt"),
        &t.join("fr2_desk_ORB.txt"),
        0.2,
    );
}
