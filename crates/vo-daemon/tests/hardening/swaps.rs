//! Swaps: refused, spoilt during the drain, a relative path.

use super::*;

/// A request the daemon refuses is recorded under the stage it asked for.
#[test]
pub(crate) fn a_refused_swap_names_the_stage_asked_for() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 30);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 60, 31), &cam);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 1.0, &[]).spawn().unwrap();
    common::wait_ready(&out, &mut child);
    // Past the client's own check (it refuses this at once): straight into the control folder.
    let rt = vo_daemon::runtime::RuntimeDir::open().unwrap();
    let (dir, _) = vo_daemon::control::find(&rt, Some(&out)).unwrap();
    let id = dir
        .submit(&vo_daemon::records::SwapRequest {
            stage: vo_daemon::contract::Stage::Lstm,
            implementation: "no-such-lstm".into(),
        })
        .unwrap();
    let o = vo_daemon::control::await_outcome(&dir, &id, Duration::from_secs(60)).unwrap();
    assert_eq!(o.stage, Some(vo_daemon::contract::Stage::Lstm));
    assert!(o.error.is_some_and(|e| e.contains("unknown lstm implementation")));
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// SIGSTOP the LSTM, ask for a swap, make its executable unrunnable during the drain,
/// SIGCONT: the swap fails, the old implementation goes on, the stream stays exact.
#[test]
pub(crate) fn a_swap_target_spoilt_during_the_drain_fails_the_swap_not_the_daemon() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 34);
    let cam = d.path().join("cam");
    let n = 150;
    common::write_frames(&common::drive(128, 64, n, 35), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 20, &mut child);
    let target = common::recording_stage(d.path(), "my-lstm", &d.path().join("ran.txt"));
    let lstm = common::stage_pid(child.id(), "lstm");
    // SAFETY: signals to a stage of the daemon we started.
    unsafe { libc::kill(lstm as i32, libc::SIGSTOP) };
    let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["swap", "lstm", "--no-wait", "--impl"])
        .arg(&target)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rt = vo_daemon::runtime::RuntimeDir::open().unwrap();
    let (dir, _) = vo_daemon::control::find(&rt, Some(&out)).unwrap();
    let start = Instant::now();
    while std::fs::read_dir(dir.control()).unwrap().next().is_some() {
        assert!(start.elapsed() < Duration::from_secs(60), "request never taken");
        std::thread::sleep(Duration::from_millis(10));
    }
    // The request file goes when it is read and is checked a moment later: spoil the target
    // only once that check is surely done (the drain cannot end while the LSTM is stopped), so
    // that it is the recheck before the new stage starts that refuses it.
    std::thread::sleep(Duration::from_millis(500));
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o644)).unwrap();
    unsafe { libc::kill(lstm as i32, libc::SIGCONT) };
    let o = common::finish(child, Duration::from_secs(120));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    let st = common::status(&out);
    let failed = st.swaps.iter().find(|s| s.error.is_some()).expect("a failed swap");
    let e = failed.error.as_deref().unwrap();
    assert!(e.contains("not executable") && e.contains("stays on f32"), "{e}");
    assert!(!d.path().join("ran.txt").exists(), "the spoilt target never ran");
    common::assert_same_text(&out, &reference);
}

/// `swap --impl ./x` names the client's `./x`, not one in the daemon's folder.
#[test]
pub(crate) fn a_relative_impl_is_the_clients_file() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 42);
    let cam = d.path().join("cam");
    let n = 120;
    common::write_frames(&common::drive(128, 64, n, 43), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let (daemon_dir, client_dir) = (d.path().join("daemon"), d.path().join("client"));
    std::fs::create_dir_all(&daemon_dir).unwrap();
    std::fs::create_dir_all(&client_dir).unwrap();
    let marker = d.path().join("ran.txt");
    common::recording_stage(&client_dir, "x", &marker);
    // A decoy of the same name where the daemon runs: it must not be the one that runs.
    common::executable(
        &daemon_dir.join("x"),
        &format!("#!/bin/sh\necho decoy >> '{}'\nexit 1\n", marker.display()),
    );
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &[])
        .current_dir(&daemon_dir)
        .spawn()
        .unwrap();
    common::wait_lines(&out, 20, &mut child);
    let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["swap", "cnn", "--impl", "./x", "--out"])
        .arg(&out)
        .current_dir(&client_dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&marker).unwrap().trim(), "x");
    common::assert_same_text(&out, &reference);
}
