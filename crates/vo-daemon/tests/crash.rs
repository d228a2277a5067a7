//! kill -9 of each stage process in turn while the daemon runs: the daemon notices, restarts
//! the stages, replays the frames that were in flight, and the LSTM continues from its saved
//! state. The trajectory equals the uninterrupted run; every frame is written once.

mod common;

use std::time::{Duration, Instant};

#[test]
fn kill_9_of_each_stage_is_recovered_without_loss_or_duplicates() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 6);
    let cam = d.path().join("cam");
    let n = 70;
    common::write_frames(&common::drive(192, 64, n, 51), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    let start = Instant::now();
    for (stage, at) in [("cnn", 10), ("lstm", 30), ("decode", 50)] {
        while common::lines(&out) < at {
            assert!(
                start.elapsed() < Duration::from_secs(180),
                "no progress before killing {stage}"
            );
            assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
            std::thread::sleep(Duration::from_millis(5));
        }
        let pid = common::stage_pid(child.id(), stage);
        unsafe {
            libc::kill(pid as i32, libc::SIGKILL);
        }
    }
    let o = common::finish(child, Duration::from_secs(180));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert_eq!(log.matches("restarting the stages").count(), 3, "{log}");
    common::assert_same_text(&out, &reference);
    let frames: Vec<u64> = common::events(&out).iter().map(|e| e.frame).collect();
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
}
