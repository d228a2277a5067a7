//! Hardening, round 2, written as the findings: the stall after a stage crash, a late file
//! and every kind of restart, a stage that never becomes ready, too many cameras, two
//! daemons with the same relative --out, a refused swap's record, `status` into a closed pipe.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use vo_synth::frame_name;

/// kill -9 of the CNN, the LSTM, then the decode stage while a camera writes 20 frames a second: the
/// poses go on after about a stage's start-up, not after the 3 s stop grace that the old
/// restart waited out on a decode stage still draining into its dead neighbour. The bound
/// asserted is that grace (a structural check: the wait is gone), the measured gap printed.
#[test]
fn a_stage_crash_costs_a_restart_not_the_stop_grace() {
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
fn a_late_file_is_one_error_and_no_restart_redoes_posed_frames() {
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
fn a_stage_that_never_becomes_ready_fails_its_swap_after_the_start_timeout() {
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

/// More cameras than the contract carries: refused at the command line, naming the limit.
#[test]
fn more_cameras_than_the_contract_holds_are_refused_at_once() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 27);
    let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
    c.args(["run", "--model"])
        .arg(&m)
        .arg("--out-dir")
        .arg(d.path().join("outs"));
    for k in 0..300 {
        c.arg("--camera")
            .arg(format!("c{k}={}", d.path().join(format!("c{k}")).display()));
    }
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("300 cameras: one daemon serves at most 256"), "{err}");
}

/// Two daemons in folders A and B, each `--out traj.txt`: `status --out traj.txt` from A is
/// A's daemon, and the absolute path from anywhere finds the same one.
#[test]
fn a_relative_out_means_the_clients_folder() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 28);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 4, 29), &cam);
    let mut pids = Vec::new();
    for name in ["a", "b"] {
        let dir = d.path().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let o = common::daemon(&cam, &m, Path::new("traj.txt"), 0.5, &[])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let st = common::status(&dir.join("traj.txt"));
        pids.push(st.pid);
    }
    assert_ne!(pids[0], pids[1]);
    for (k, name) in ["a", "b"].iter().enumerate() {
        let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
            .args(["status", "--json", "--out", "traj.txt"])
            .current_dir(d.path().join(name))
            .output()
            .unwrap();
        let st: vo_daemon::records::Status = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(st.pid, pids[k], "status from {name}");
        let abs: PathBuf = std::fs::canonicalize(d.path().join(name)).unwrap().join("traj.txt");
        assert_eq!(st.cameras[0].out, abs.display().to_string());
    }
}

/// A request the daemon refuses is recorded under the stage it asked for.
#[test]
fn a_refused_swap_names_the_stage_asked_for() {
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

/// `vo-daemon status | head`: a reader that has gone ends the command quietly, no panic.
#[test]
fn status_into_a_closed_pipe_does_not_panic() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 32);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 3, 33), &cam);
    let out = d.path().join("traj.txt");
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    assert!(o.status.success());
    use std::os::fd::FromRawFd;
    let mut fds = [0i32; 2];
    // SAFETY: pipe(2) into an array of two; the read end is closed at once.
    let w = unsafe {
        assert_eq!(libc::pipe(fds.as_mut_ptr()), 0);
        libc::close(fds[0]);
        std::os::fd::OwnedFd::from_raw_fd(fds[1])
    };
    let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["status", "--out"])
        .arg(&out)
        .stdout(w)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

/// SIGSTOP the LSTM, ask for a swap, make its executable unrunnable during the drain,
/// SIGCONT: the swap fails, the old implementation goes on, the stream stays exact.
#[test]
fn a_swap_target_spoilt_during_the_drain_fails_the_swap_not_the_daemon() {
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

/// The low findings, one run each: a late file while no daemon ran gets its record (and the
/// backlog reads 0); a deleted stream identity is refused; a second name of the trajectory
/// (a hard link) or a name sharing its state folder is refused while a daemon writes it;
/// requests naming 600 KB leave a status file `status` can read.
#[test]
fn the_low_findings() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 36);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 10, 37), &cam);
    let out = d.path().join("traj.txt");
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Late, while no daemon ran.
    std::fs::copy(cam.join(frame_name(5)), cam.join("000005b.png")).unwrap();
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let late: Vec<_> = common::errors(&out)
        .into_iter()
        .filter(|(f, _)| f == "000005b.png")
        .collect();
    assert_eq!(late.len(), 1, "{late:?}");
    assert!(late[0].1.contains("while no daemon ran"), "{late:?}");
    assert_eq!(common::lines(&out), 10);
    assert_eq!(common::status(&out).cameras[0].lag_files, 0);
    // Both names of one file, and two outputs sharing traj.state, while a daemon runs.
    let mut child = common::daemon(&cam, &m, &out, 30.0, &[]).spawn().unwrap();
    common::wait_ready(&out, &mut child);
    let link = d.path().join("other.txt");
    std::fs::hard_link(&out, &link).unwrap();
    let o = common::daemon(&cam, &m, &link, 0.5, &[]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("being written by another vo-daemon"), "{err}");
    let tum = d.path().join("traj.tum");
    let o = common::daemon(&cam, &m, &tum, 0.5, &["--format", "tum"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("share this state folder"), "{err}");
    // Requests naming 600 KB each.
    let rt = vo_daemon::runtime::RuntimeDir::open().unwrap();
    let (dir, _) = vo_daemon::control::find(&rt, Some(&out)).unwrap();
    for _ in 0..2 {
        let id = dir
            .submit(&vo_daemon::records::SwapRequest {
                stage: vo_daemon::contract::Stage::Cnn,
                implementation: "x".repeat(600_000),
            })
            .unwrap();
        let o = vo_daemon::control::await_outcome(&dir, &id, Duration::from_secs(60)).unwrap();
        assert!(o.error.is_some_and(|e| e.len() < 5000));
    }
    assert!(common::status(&out).swaps.len() >= 2);
    // SAFETY: kill(2) on the daemon we started: a drain.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = common::finish(child, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The identity deleted, another model: refused, not mixed in.
    std::fs::remove_file(d.path().join("traj.state/stream.json")).unwrap();
    let other = common::model(&d.path().join("m2"), 64, 64, 8, 38);
    let o = common::daemon(&cam, &other, &out, 0.5, &[]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("stream identity") && err.contains("is missing"), "{err}");
    assert_eq!(common::lines(&out), 10);
}

/// SIGTERM while a stage never connects: the daemon stops at once (nothing can be in flight
/// before every stage is up), without waiting out the start timeout, and exits 0.
#[test]
fn a_signal_while_a_stage_is_starting_stops_the_daemon_at_once() {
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

/// More cameras than the open-file limit allows (a hard limit of 200, 100 cameras): a clear
/// error naming the limit, before anything runs.
#[test]
fn cameras_past_the_open_file_limit_are_a_clear_error() {
    use std::os::unix::process::CommandExt;
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 41);
    let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
    c.args(["run", "--model"])
        .arg(&m)
        .arg("--out-dir")
        .arg(d.path().join("outs"));
    for k in 0..100 {
        c.arg("--camera")
            .arg(format!("c{k}={}", d.path().join(format!("c{k}")).display()));
    }
    // SAFETY: setrlimit between fork and exec, async-signal-safe.
    unsafe {
        c.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 200,
                rlim_max: 200,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("100 cameras need about") && err.contains("the limit is 200"),
        "{err}"
    );
}

/// `swap --impl ./x` names the client's `./x`, not one in the daemon's folder.
#[test]
fn a_relative_impl_is_the_clients_file() {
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
