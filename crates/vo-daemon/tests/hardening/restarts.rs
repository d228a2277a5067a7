//! Crashes, late files and stages that never start: what a restart costs and keeps.

use super::*;

/// kill -9 of the CNN, the LSTM, then the decode stage while a camera writes 20 frames a second: the
/// poses go on after about a stage's start-up, not after the 3 s stop grace that the old
/// restart waited out on a decode stage still draining into its dead neighbour. The bound
/// asserted is that grace (a structural check: the wait is gone), the measured gap printed.
#[test]
pub(crate) fn a_stage_crash_costs_a_restart_not_the_stop_grace() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 21);
    let n = 90;
    let dr = common::drive(192, 64, n, 22);
    let all = d.path().join("all");
    common::write_frames(&dr, &all);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &all, &reference);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    let writer = {
        let (all, cam) = (all.clone(), cam.clone());
        std::thread::spawn(move || {
            for k in 0..n {
                let tmp = cam.join(format!(".{}", frame_name(k)));
                std::fs::copy(all.join(frame_name(k)), &tmp).unwrap();
                std::fs::rename(&tmp, cam.join(frame_name(k))).unwrap();
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    for (stage, at) in [("cnn", 20), ("lstm", 45), ("decode", 70)] {
        common::wait_lines(&out, at, &mut child);
        common::kill9(common::stage_pid(child.id(), stage));
    }
    writer.join().unwrap();
    let o = common::finish(child, Duration::from_secs(180));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert_eq!(log.matches("restarting the stages").count(), 3, "{log}");
    common::assert_same_text(&out, &reference);
    let written: Vec<u64> = common::events(&out)
        .iter()
        .filter_map(|e| e.pose().map(|p| p.written_ns))
        .collect();
    assert_eq!(written.len(), n);
    let gap = written.windows(2).map(|w| w[1].saturating_sub(w[0])).max().unwrap() as f64 * 1e-9;
    eprintln!("largest gap between two poses, kill -9 of cnn, lstm and decode at 20 Hz: {gap:.3} s");
    assert!(gap < 2.5, "poses stalled {gap:.3} s after a stage crash");
}

/// 40 frames posed, then `000020b.png` arrives late: one error record, and the 40 rows stay
/// 40 across an idle exit, kill -9 of the daemon, a swap and a CNN crash; a frame after them
/// continues the trajectory exactly.
#[test]
pub(crate) fn a_late_file_is_one_error_and_no_restart_redoes_posed_frames() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 23);
    let n = 41;
    let dr = common::drive(128, 64, n, 24);
    let all = d.path().join("all");
    common::write_frames(&dr, &all);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &all, &reference);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    for k in 0..40 {
        std::fs::copy(all.join(frame_name(k)), cam.join(frame_name(k))).unwrap();
    }
    let out = d.path().join("traj.txt");
    let daemon = || common::daemon(&cam, &m, &out, 1.5, &[]);
    let check = |what: &str, rows: usize| {
        assert_eq!(common::lines(&out), rows, "after {what}");
        let late: Vec<_> = common::errors(&out)
            .into_iter()
            .filter(|(f, _)| f == "000020b.png")
            .collect();
        assert_eq!(late.len(), 1, "after {what}: {late:?}");
    };
    let mut child = daemon().spawn().unwrap();
    common::wait_lines(&out, 40, &mut child);
    std::fs::copy(all.join(frame_name(20)), cam.join("000020b.png")).unwrap();
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check("the late file", 40);

    let o = daemon().output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check("an idle exit", 40);

    let mut child = daemon().spawn().unwrap();
    common::wait_ready(&out, &mut child);
    let kids = common::children_of(child.id());
    common::kill9(child.id());
    kids.into_iter().for_each(common::kill9);
    let _ = child.wait();
    check("kill -9 of the daemon", 40);

    let long = || common::daemon(&cam, &m, &out, 30.0, &[]);
    let mut child = long().spawn().unwrap();
    common::wait_ready(&out, &mut child);
    // To a wrapper of the built-in stage: the same numbers, so the trajectory stays exact.
    let wrapper = common::recording_stage(d.path(), "my-cnn", &d.path().join("ran.txt"));
    let o = common::swap(&out, "cnn", &wrapper);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    common::wait_ready(&out, &mut child);
    check("a swap", 40);
    common::kill9(common::stage_pid(child.id(), "cnn"));
    let start = Instant::now();
    while common::status(&out).restarts == 0 {
        assert!(start.elapsed() < Duration::from_secs(60), "no restart seen");
        std::thread::sleep(Duration::from_millis(20));
    }
    common::wait_ready(&out, &mut child);
    check("a CNN crash", 40);
    std::fs::copy(all.join(frame_name(40)), cam.join(frame_name(40))).unwrap();
    common::wait_lines(&out, 41, &mut child);
    // SAFETY: kill(2) on the daemon we started: a drain, then exit 0.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let o = common::finish(child, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check("a frame after them", 41);
    common::assert_same_text(&out, &reference);
}

/// A stage implementation that never connects: after --start-timeout the swap fails, the
/// old implementation goes on, and the stream is exact.
#[test]
pub(crate) fn a_stage_that_never_becomes_ready_fails_its_swap_after_the_start_timeout() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 25);
    let cam = d.path().join("cam");
    let n = 120;
    common::write_frames(&common::drive(128, 64, n, 26), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &["--start-timeout", "2"])
        .spawn()
        .unwrap();
    common::wait_lines(&out, 20, &mut child);
    let sleeper = d.path().join("sleeper.sh");
    common::executable(&sleeper, "#!/bin/sh\nexec sleep 1000\n");
    let o = common::swap(&out, "lstm", &sleeper);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("did not connect within") && err.contains("stays on f32"),
        "{err}"
    );
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    common::assert_same_text(&out, &reference);
}

/// SIGTERM while a stage never connects: the daemon stops at once (nothing can be in flight
/// before every stage is up), without waiting out the start timeout, and exits 0.
#[test]
pub(crate) fn a_signal_while_a_stage_is_starting_stops_the_daemon_at_once() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 39);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 5, 40), &cam);
    let sleeper = d.path().join("sleeper.sh");
    common::executable(&sleeper, "#!/bin/sh\nexec sleep 1000\n");
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 30.0, &["--cnn-impl", sleeper.to_str().unwrap()])
        .spawn()
        .unwrap();
    let start = Instant::now();
    while common::children_of(child.id()).len() < 3 {
        assert!(start.elapsed() < Duration::from_secs(60), "stages never started");
        assert!(child.try_wait().unwrap().is_none());
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: kill(2) on the daemon we started.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = common::finish(child, Duration::from_secs(60));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("stopped while a stage was starting"), "{log}");
    assert_eq!(common::lines(&out), 0);
}
