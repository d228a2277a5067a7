//! The `vo-eval` command line: JSON keys, plots, tables, and clear errors on bad input.

use std::path::Path;
use std::process::{Command, Output};
use vo_io::Se3;
use vo_io::geometry::{PoseVector, integrate_vectors};
use vo_io::poses::write_kitti;

fn vo_eval(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vo-eval")).args(args).output().unwrap()
}

/// A 600 m drive, 0.1 m per frame, with a slight lateral weave (so that alignment is not
/// degenerate while a 1 % scale error still reads 1.00 %).
fn drive() -> Vec<Se3> {
    integrate_vectors(Se3::IDENTITY, &vec![PoseVector([0.0, 0.0, 0.0, 0.0, 0.0, 0.1]); 6000])
        .into_iter()
        .map(|p| Se3::new(p.r, [0.5 * (p.t[2] * std::f64::consts::TAU / 100.0).sin(), 0.0, p.t[2]]))
        .collect()
}

fn scaled(p: &[Se3], s: f64) -> Vec<Se3> {
    p.iter().map(|q| Se3::new(q.r, q.t.map(|v| v * s))).collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn kitti_json_plots_and_table() {
    let d = tempfile::tempdir().unwrap();
    let gt = drive();
    for (dir, scale) in [("gt", 1.0), ("a", 1.01), ("b", 1.03)] {
        std::fs::create_dir_all(d.path().join(dir)).unwrap();
        for seq in ["03", "04"] {
            write_kitti(&d.path().join(dir).join(format!("{seq}.txt")), &scaled(&gt, scale)).unwrap();
        }
    }
    let g = d.path().join("gt/03.txt");
    let e = d.path().join("a/03.txt");
    let plots = d.path().join("plots");
    let out = vo_eval(&["kitti", "--gt", s(&g), "--est", s(&e), "--json", "--plot", s(&plots)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["t_rel_pct"].as_f64().unwrap() - 1.0).abs() < 1e-3, "{v}");
    assert!(v["r_rel_deg_per_100m"].as_f64().unwrap() < 1e-6);
    assert!(v["segments"].as_u64().unwrap() > 100);
    assert!(v["ate_rmse_m"].as_f64().unwrap() > 0.5);
    for f in ["trajectory", "error_vs_length", "error_vs_speed"] {
        for ext in ["png", "svg"] {
            let p = plots.join(format!("{f}.{ext}"));
            assert!(std::fs::metadata(&p).unwrap().len() > 1000, "{}", p.display());
        }
    }
    // Sim(3) alignment removes a pure scale error.
    let out = vo_eval(&["kitti", "--gt", s(&g), "--est", s(&e), "--json", "--align", "sim3"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["t_rel_pct"].as_f64().unwrap() < 1e-9, "{v}");

    let out = vo_eval(&[
        "table",
        "--gt-dir",
        s(&d.path().join("gt")),
        "--est-dir",
        &format!("{},{}", s(&d.path().join("a")), s(&d.path().join("b"))),
        "--seqs",
        "03,04",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(out.status.success());
    assert!(text.contains("| 03 | 1.00 | 0.00 | 3.00 | 0.00 |"), "{text}");
    assert!(
        text.contains("| Mean (of sequences) | 1.00 | 0.00 | 3.00 | 0.00 |"),
        "{text}"
    );
    assert!(text.contains("Pooled"));
}

#[test]
fn ape_and_rpe_json_keys() {
    let d = tempfile::tempdir().unwrap();
    let g = d.path().join("gt.txt");
    let e = d.path().join("est.txt");
    write_kitti(&g, &drive()).unwrap();
    write_kitti(&e, &scaled(&drive(), 1.02)).unwrap();
    for args in [
        vec![
            "ape",
            "--format",
            "kitti",
            "--gt",
            s(&g),
            "--est",
            s(&e),
            "--align",
            "se3",
            "--json",
        ],
        vec![
            "rpe",
            "--format",
            "kitti",
            "--gt",
            s(&g),
            "--est",
            s(&e),
            "--delta",
            "10",
            "--delta-unit",
            "m",
            "--json",
        ],
        vec![
            "rpe",
            "--gt",
            s(&g),
            "--est",
            s(&e),
            "--delta",
            "1",
            "--delta-unit",
            "frames",
            "--rotation",
            "--json",
        ],
    ] {
        let out = vo_eval(&args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for k in ["rmse", "mean", "median", "std", "min", "max"] {
            assert!(v[k].is_number(), "{args:?} lacks {k}: {v}");
        }
    }
    // RPE over 10 m of a 2 % scale error is 0.2 m per pair.
    let out = vo_eval(&[
        "rpe",
        "--gt",
        s(&g),
        "--est",
        s(&e),
        "--delta",
        "10",
        "--delta-unit",
        "m",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["mean"].as_f64().unwrap() - 0.2).abs() < 0.03, "{v}");
}

#[test]
fn bad_input_names_the_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let g = d.path().join("gt.txt");
    write_kitti(&g, &drive()).unwrap();
    let row = "1 0 0 0 0 1 0 0 0 0 1 0";
    let short = d.path().join("short.txt");
    write_kitti(&short, &drive()[..991]).unwrap();
    let eleven = d.path().join("eleven.txt");
    std::fs::write(&eleven, format!("{row}\n{row}\n1 0 0 0 0 1 0 0 0 0 1\n")).unwrap();
    let nan = d.path().join("nan.txt");
    std::fs::write(&nan, format!("{row}\n1 0 0 nan 0 1 0 0 0 0 1 0\n")).unwrap();
    let empty = d.path().join("empty.txt");
    std::fs::write(&empty, "").unwrap();
    let cases: Vec<(&Path, &Path, String)> = vec![
        (
            &g,
            &short,
            format!("{} has 6001 poses but {} has 991", g.display(), short.display()),
        ),
        (&g, &eleven, format!("{}:3: expected 12 values", eleven.display())),
        (&g, &nan, format!("{}:2: value 4 is not finite", nan.display())),
        (&g, &empty, format!("{}: file is empty", empty.display())),
        (
            &short,
            &short,
            format!("{}: ground truth is only 99.0 m long", short.display()),
        ),
    ];
    for (gt, est, want) in cases {
        let out = vo_eval(&["kitti", "--gt", s(gt), "--est", s(est)]);
        let err = String::from_utf8_lossy(&out.stderr);
        println!("{err}");
        assert_eq!(out.status.code(), Some(1));
        assert!(err.contains(&want), "wanted {want:?} in {err:?}");
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn a_pose_whose_rotation_is_not_a_rotation_is_refused_with_its_line() {
    let d = tempfile::tempdir().unwrap();
    let gt = d.path().join("gt.txt");
    write_kitti(&gt, &drive()[..2000]).unwrap();
    let est = d.path().join("est.txt");
    let mut text = std::fs::read_to_string(&gt).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    let mut bad: Vec<String> = rows.iter().map(|r| r.to_string()).collect();
    bad[41] = "0 0 0 0 0 0 0 0 0 0 0 0".into();
    text = bad.join("\n") + "\n";
    std::fs::write(&est, text).unwrap();
    let o = vo_eval(&["kitti", "--gt", s(&gt), "--est", s(&est)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("est.txt:42") && err.contains("not a rotation"), "{err}");
}
