//! A clean shutdown of the pipeline (its own test binary, so that no other test's services
//! are in /dev/shm meanwhile): same trajectory as vo-infer, batched LSTM included, nothing of
//! ours left behind.

mod common;

use common::{daemon, drive, finish, vo_infer};
use std::process::Command;
use std::time::Duration;
use vo_daemon::link::ipc_footprint;

#[test]
fn pipeline_equals_vo_infer_and_leaves_nothing_behind() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 11);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let dr = drive(192, 64, 40, 21);
    let mut buf = Vec::new();
    for k in 0..dr.len() {
        dr.write_png(k, &cam.join(vo_synth::frame_name(k)), &mut buf).unwrap();
    }
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    let before = ipc_footprint();
    let out = d.path().join("traj.txt");
    let child = daemon(&cam, &m, &out, 1.5, &[]).spawn().unwrap();
    let o = finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
    let events = std::fs::read_to_string(out.with_extension("events.jsonl")).unwrap();
    assert_eq!(events.lines().count(), 40);
    let first: serde_json::Value = serde_json::from_str(events.lines().nth(1).unwrap()).unwrap();
    assert!(
        first["cnn_ms"].as_f64().unwrap() > 0.0 && first["file"] == "000001.png",
        "{first}"
    );
    // The 40 files were there before the start, so the LSTM stage batched them: the equality
    // above covers the batched path too.
    let batched = events
        .lines()
        .filter(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["lstm_batch"] == 4)
        .count();
    assert!(batched >= 4, "{batched} frames computed in batches of 4");
    let after = ipc_footprint();
    let leaked: Vec<&String> = after.difference(&before).collect();
    assert!(leaked.is_empty(), "left behind: {leaked:?}");
    // Status of the finished run.
    let st = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args([
            "status",
            "--status-file",
            out.with_extension("status.json").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(
        st.status.success() && text.contains("written 40") && text.contains("cnn"),
        "{text}"
    );
}
