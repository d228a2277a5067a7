//! Hardening, round 2, written as the findings: the stall after a stage crash, a late file
//! and every kind of restart, a stage that never becomes ready, too many cameras, two
//! daemons with the same relative --out, a refused swap's record, `status` into a closed pipe.

#[path = "../common/mod.rs"]
mod common;
mod restarts;
mod swaps;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use vo_synth::frame_name;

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
