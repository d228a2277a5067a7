//! `vo-infer --rerun` and `vo-eval kitti --rerun`, read back with rerun-sdk's own reader
//! (tools/crosscheck/read_rrd.py): every frame's pose equal to the trajectory file's row and
//! its thumbnail (offline runs wait for each), the ground truth as one static line beside the
//! estimate. The daemon's view has its own test (vo-daemon/tests/rerun.rs).

use std::path::Path;
use std::process::Command;
use vo_tests::{bin, python_with, root, skip};

const TEST: &str = "rerun_view";

fn ok(cmd: &mut Command) -> String {
    let o = cmd.output().expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read_back(py: &Path, rrd: &Path) -> serde_json::Map<String, serde_json::Value> {
    let o = Command::new(py)
        .arg(root().join("tools/crosscheck/read_rrd.py"))
        .arg(rrd)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn entity<'a>(m: &'a serde_json::Map<String, serde_json::Value>, e: &str) -> &'a Vec<serde_json::Value> {
    m.get(e)
        .and_then(|v| v.as_array())
        .unwrap_or_else(|| panic!("no {e} in {:?}", m.keys().collect::<Vec<_>>()))
}

fn kitti_translations(p: &Path) -> Vec<[f64; 3]> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[3], v[7], v[11]]
        })
        .collect()
}

/// The camera poses of `stream` equal `want`, frame 0, 1, 2, ...
fn same_poses(view: &serde_json::Map<String, serde_json::Value>, stream: &str, want: &[[f64; 3]]) {
    let rows = entity(view, &format!("/world/{stream}/camera"));
    assert_eq!(rows.len(), want.len());
    for (k, (row, t)) in rows.iter().zip(want).enumerate() {
        assert_eq!(row["frame"].as_u64(), Some(k as u64));
        let got = &row["Transform3D:translation"][0];
        for i in 0..3 {
            let g = got[i].as_f64().unwrap();
            assert!(
                (g - t[i]).abs() <= 1e-5 * (1.0 + t[i].abs()),
                "frame {k}: {got} vs {t:?}"
            );
        }
    }
}

#[test]
fn vo_infer_and_vo_eval_log_what_they_wrote() {
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    ok(Command::new(bin("vo-synth")).arg("--out").arg(p("seq")).args([
        "--frames", "10", "--width", "128", "--height", "64", "--seed", "2", "--quiet",
    ]));
    ok(Command::new(bin("vo-model"))
        .args(["init", "--preset", "deepvo-pytorch", "--height", "64", "--width", "128"])
        .args(["--hidden", "16", "--seed", "1", "--out"])
        .arg(p("model")));
    let infer = |extra: &[&str]| {
        let mut c = Command::new(bin("vo-infer"));
        c.arg("--model").arg(p("model")).arg("--images").arg(p("seq/image_2"));
        c.arg("--out").arg(p("est.txt")).args(extra);
        c.output().unwrap()
    };
    let rrd = p("infer.rrd");
    let gt_file = p("seq/poses.txt");
    let o = infer(&["--rerun", rrd.to_str().unwrap(), "--view-gt", gt_file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && err.contains("built without rerun") {
        assert!(
            err.contains("--features rerun"),
            "the error says how to get rerun: {err}"
        );
        skip(
            TEST,
            "vo-infer was built without rerun (tools/test.sh builds with --features vo-view/rerun)",
        );
        return;
    }
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bad = infer(&["--rerun-connect", "no-port"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("'no-port' is not a rerun address"));
    let Some(py) = python_with(TEST, "rerun") else {
        return;
    };
    let est = kitti_translations(&p("est.txt"));
    let view = read_back(&py, &rrd);
    same_poses(&view, "estimate", &est);
    let frames = entity(&view, "/frames/estimate");
    assert_eq!(frames.len(), est.len(), "offline: every frame has its thumbnail");
    assert!(frames.iter().all(|r| r["Image:buffer"][0] == 128 * 64 * 3));
    ground_truth(&view, "estimate", &gt_file);

    // vo-eval needs 100 m of path: a straight drive of 200 m, the estimate 2 % short.
    let row = |z: f64| format!("1 0 0 0 0 1 0 0 0 0 1 {z}\n");
    let long_gt = p("gt200.txt");
    std::fs::write(&long_gt, (0..201).map(|k| row(k as f64)).collect::<String>()).unwrap();
    std::fs::write(p("est.txt"), (0..201).map(|k| row(0.98 * k as f64)).collect::<String>()).unwrap();
    let rrd = p("eval.rrd");
    ok(Command::new(bin("vo-eval"))
        .args(["kitti", "--gt"])
        .arg(&long_gt)
        .arg("--est")
        .arg(p("est.txt"))
        .args(["--rerun", rrd.to_str().unwrap()]));
    let view = read_back(&py, &rrd);
    same_poses(&view, "est", &kitti_translations(&p("est.txt")));
    ground_truth(&view, "est", &long_gt);
}

/// The ground truth of `stream` is one static line through the file's positions.
fn ground_truth(view: &serde_json::Map<String, serde_json::Value>, stream: &str, file: &Path) {
    let gt = entity(view, &format!("/world/{stream}/ground_truth"));
    assert!(gt.len() == 1 && gt[0]["static"] == true);
    let line = gt[0]["LineStrips3D:strips"][0].as_array().unwrap();
    let want = kitti_translations(file);
    assert_eq!(line.len(), want.len());
    for (got, t) in line.iter().zip(&want) {
        for i in 0..3 {
            assert!((got[i].as_f64().unwrap() - t[i]).abs() <= 1e-5 * (1.0 + t[i].abs()));
        }
    }
}
