//! `vo-daemon demo` at a reduced length (as fast as possible instead of 10 Hz): it runs the
//! real daemon on the bundled model, and its outputs exist and parse.

use std::process::Command;

#[test]
fn demo_runs_and_writes_what_it_promises() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["demo", "--out", out.to_str().unwrap(), "--frames", "160", "--rate", "0"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "demo: {stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{stdout}");
    let traj = vo_io::poses::read_kitti(&out.join("trajectory.txt")).unwrap();
    let gt = vo_io::poses::read_kitti(&out.join("ground_truth.txt")).unwrap();
    assert_eq!((traj.poses.len(), gt.poses.len()), (160, 160));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let t_rel = m["t_rel_pct"]
        .as_f64()
        .expect("a 160-frame drive is long enough for 100 m segments");
    assert!(t_rel.is_finite() && t_rel > 0.0);
    assert!(stdout.contains(&format!("t_rel      {t_rel:.2} %")), "{stdout}");
    for f in ["trajectory.png", "trajectory.svg", "error_vs_length.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        assert!(bytes.len() > 1000, "{f} is {} bytes", bytes.len());
    }
    assert_eq!(&std::fs::read(out.join("trajectory.png")).unwrap()[1..4], b"PNG");
    assert_eq!(std::fs::read_dir(out.join("camera")).unwrap().count(), 160);
    // A second run into the same folder starts afresh (the daemon must not resume the first).
    let again = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["demo", "--out", out.to_str().unwrap(), "--frames", "160", "--rate", "0"])
        .output()
        .unwrap();
    assert!(again.status.success());
    assert_eq!(
        String::from_utf8_lossy(&again.stdout).lines().nth(1),
        stdout.lines().nth(1)
    );
    // A folder the demo did not make is refused, not emptied.
    let other = d.path().join("mine");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "keep").unwrap();
    let refused = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args([
            "demo",
            "--out",
            other.to_str().unwrap(),
            "--frames",
            "10",
            "--rate",
            "0",
        ])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("was not made by vo-daemon demo"));
    assert!(other.join("notes.txt").exists());
}
