//! Swapping stages mid-stream on a 300-frame drive: CNN to the one-thread implementation, then
//! the LSTM. The trajectory equals the no-swap run to the last digit, no frame is missing or
//! repeated, and the gap in output at each swap is reported.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn swap_cnn_then_lstm_changes_no_digit() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 8);
    let cam = d.path().join("cam");
    let n = 300;
    common::write_frames(&common::drive(128, 64, n, 61), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let status = out.with_extension("status.json");
    let child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    let start = Instant::now();
    for (stage, at) in [("cnn", 80), ("lstm", 180)] {
        while common::lines(&out) < at {
            assert!(
                start.elapsed() < Duration::from_secs(180),
                "no progress before swapping {stage}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
            .args([
                "swap",
                stage,
                "--impl",
                "faer-1t",
                "--status-file",
                status.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = common::finish(child, Duration::from_secs(240));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(
        log.contains("swap: cnn now runs faer-1t") && log.contains("swap: lstm now runs faer-1t"),
        "{log}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
    let ev = common::events(&out);
    let frames: Vec<u64> = ev.iter().map(|e| e["frame"].as_u64().unwrap()).collect();
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
    let t: Vec<f64> = ev.iter().map(|e| e["written_ns"].as_f64().unwrap() * 1e-6).collect();
    let mut gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "output gaps: median {:.1} ms, the two largest (the swaps) {:.0} ms and {:.0} ms",
        gaps[gaps.len() / 2],
        gaps[gaps.len() - 1],
        gaps[gaps.len() - 2]
    );
    let producers: Vec<&str> = ev.iter().filter_map(|e| e["producer"].as_str()).collect();
    assert!(producers.iter().any(|p| p.starts_with("lstm")));
}
