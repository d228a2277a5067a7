//! A clean shutdown of the pipeline (its own test binary, so that no other test's services
//! are in /dev/shm meanwhile): same trajectory as vo-infer, batched LSTM included, nothing of
//! ours left behind.

mod common;

use common::{daemon, drive, finish, vo_infer};
use std::process::Command;
use std::time::Duration;
use vo_daemon::link::Ipc;
use vo_daemon::runtime::RuntimeDir;

fn ipc_footprint() -> std::collections::HashSet<String> {
    Ipc {
        root: RuntimeDir::open().unwrap().ipc_root(),
    }
    .footprint()
}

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
    let events = common::events(&out);
    assert_eq!(events.len(), 40);
    let second = &events[1];
    assert!(
        second.pose().unwrap().cnn_ms > 0.0 && second.file == "000001.png",
        "{second:?}"
    );
    // The 40 files were there before the start, so the LSTM stage batched them: the equality
    // above covers the batched path too.
    let batched = events.iter().filter(|e| e.pose().unwrap().lstm_batch == 4).count();
    assert!(batched >= 4, "{batched} frames computed in batches of 4");
    let after = ipc_footprint();
    let leaked: Vec<&String> = after.difference(&before).collect();
    assert!(leaked.is_empty(), "left behind: {leaked:?}");
    // Status of the finished run.
    let st = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["status", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(
        st.status.success() && text.contains("written 40") && text.contains("cnn"),
        "{text}"
    );
}
