//! `vo-eval kitti` against a port of the KITTI devkit's evaluate_odometry.cpp
//! (tools/oracles/kitti_devkit.py: the devkit's float/double arithmetic step by step, acosf
//! from the same libm) on real estimates of KITTI 00 (ORB-SLAM, S-PTAM): the same segments,
//! every segment's errors equal to the bit, t_rel and r_rel equal to 1e-9 relative (in fact
//! exactly), stats.txt's digits the same. The precise arithmetic's difference is printed.

use std::path::Path;
use std::process::Command;
use vo_eval::kitti::{Arithmetic, evaluate_with, sequence_errors};
use vo_io::poses::read_kitti;
use vo_tests::{python_with, root, shared_data};

fn check(gt: &Path, est: &Path, py: &Path) {
    let o = Command::new(py)
        .arg(root().join("tools/oracles/kitti_devkit.py"))
        .args([gt, est])
        .output()
        .unwrap();
    assert!(o.status.success(), "oracle: {}", String::from_utf8_lossy(&o.stderr));
    let dev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (g, e) = (read_kitti(gt).unwrap().poses, read_kitti(est).unwrap().poses);
    let ours = sequence_errors(&g, &e, Arithmetic::Devkit);
    let theirs = dev["segments"].as_array().unwrap();
    assert_eq!(ours.len(), theirs.len(), "segment count");
    for (a, b) in ours.iter().zip(theirs) {
        assert_eq!(a.first as u64, b["first"].as_u64().unwrap());
        assert_eq!(a.len, b["len"].as_f64().unwrap());
        for (k, v) in [("r_err", a.r_err), ("t_err", a.t_err), ("speed", a.speed)] {
            assert_eq!(
                (v as f32).to_bits() as u64,
                b[k].as_u64().unwrap(),
                "segment from frame {} of {} m: {k}",
                a.first,
                a.len
            );
        }
    }
    // The CLI's numbers: t_rel = 100 · t_err, r_rel = r_err in °/100 m.
    let cli = Command::new(vo_tests::bin("vo-eval"))
        .args(["kitti", "--json", "--gt"])
        .arg(gt)
        .arg("--est")
        .arg(est)
        .output()
        .unwrap();
    assert!(cli.status.success(), "{}", String::from_utf8_lossy(&cli.stderr));
    let v: serde_json::Value = serde_json::from_slice(&cli.stdout).unwrap();
    let (t, r) = (
        v["t_rel_pct"].as_f64().unwrap(),
        v["r_rel_deg_per_100m"].as_f64().unwrap(),
    );
    let (dt, dr) = (dev["t_err"].as_f64().unwrap(), dev["r_err"].as_f64().unwrap());
    let (want_t, want_r) = (100.0 * dt, dr.to_degrees() * 100.0);
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    println!(
        "{}: t_rel {t:.7} % (devkit port {want_t:.7}, rel {:.1e}), r_rel {r:.7} °/100m (devkit {want_r:.7}, rel {:.1e}); stats.txt {}",
        est.file_name().unwrap().to_string_lossy(),
        rel(t, want_t),
        rel(r, want_r),
        dev["stats_txt"]
    );
    assert!(rel(t, want_t) <= 1e-9 && rel(r, want_r) <= 1e-9);
    assert_eq!(
        format!("{:.6} {:.6}", t / 100.0, (r / 100.0).to_radians()),
        dev["stats_txt"].as_str().unwrap(),
        "stats.txt digits"
    );
    let p = evaluate_with(&g, &e, gt, Arithmetic::Precise).unwrap();
    println!(
        "   precise arithmetic: t_rel {:.7} % (rel {:.1e}), r_rel {:.7} °/100m (rel {:.1e})",
        p.t_rel_pct,
        rel(p.t_rel_pct, t),
        p.r_rel_deg_per_100m,
        rel(p.r_rel_deg_per_100m, r)
    );
}

#[test]
fn equals_the_devkit_on_kitti_00_orb_and_sptam() {
    let Some(data) = shared_data("kitti_devkit") else {
        return;
    };
    let Some(py) = python_with("kitti_devkit", "numpy") else {
        return;
    };
    let t = data.join("trajectories");
    for est in ["KITTI_00_ORB.txt", "KITTI_00_SPTAM.txt"] {
        check(&t.join("KITTI_00_gt.txt"), &t.join(est), &py);
    }
}
