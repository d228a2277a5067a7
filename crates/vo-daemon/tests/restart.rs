//! kill -9 of the daemon and all its stages mid-stream, a torn last line, then a restart: the
//! final trajectory equals the uninterrupted run (vo-infer) and every frame is there once.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use vo_synth::frame_name;

fn daemon(cam: &Path, m: &Path, out: &Path) -> Command {
    common::daemon(cam, m, out, 2.0, &[])
}

#[test]
fn kill_9_everything_then_restart_loses_and_repeats_nothing() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 5);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let n = 60;
    common::write_frames(&common::drive(192, 64, n, 41), &cam);
    let bad = cam.join("000030b.png");
    std::fs::write(&bad, b"broken").unwrap();
    let reference = d.path().join("ref.txt");
    let good = d.path().join("good");
    std::fs::create_dir_all(&good).unwrap();
    for k in 0..n {
        std::fs::copy(cam.join(frame_name(k)), good.join(frame_name(k))).unwrap();
    }
    common::vo_infer(&m, &good, &reference);

    let out = d.path().join("traj.txt");
    let mut kills = 0;
    for target in [12usize, 35] {
        let mut child = daemon(&cam, &m, &out).spawn().unwrap();
        let start = Instant::now();
        while common::lines(&out) < target {
            assert!(start.elapsed() < Duration::from_secs(120), "no progress");
            assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
            std::thread::sleep(Duration::from_millis(5));
        }
        let kids = common::children_of(child.id());
        assert_eq!(kids.len(), 3, "three stage processes");
        common::kill9(child.id());
        for k in kids {
            common::kill9(k);
        }
        let _ = child.wait();
        kills += 1;
        // A torn line, as a kill during a write leaves.
        use std::io::Write;
        std::fs::OpenOptions::new()
            .append(true)
            .open(&out)
            .unwrap()
            .write_all(b"0.99 0.01 0.")
            .unwrap();
    }
    assert_eq!(kills, 2);
    let o = daemon(&cam, &m, &out).output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(
        log.contains("resuming after frame") && log.contains("torn last line"),
        "{log}"
    );
    common::assert_same_text(&out, &reference);
    let ev = common::events(&out);
    let frames: Vec<u64> = ev.iter().map(|e| e.frame).collect();
    assert_eq!(frames, (0..=n as u64).collect::<Vec<_>>(), "every frame once, in order");
    assert_eq!(ev.iter().filter(|e| e.pose().is_none()).count(), 1);
}
