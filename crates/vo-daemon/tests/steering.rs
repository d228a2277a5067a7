//! Who may steer a daemon, written as the attacks: a runtime folder planted by another user
//! (with a control file and a link where the status file goes), a control request from another
//! user, a swap to a file that may not run or that fails to start, two swaps back to back, a
//! swap with no daemon, and a user running after root.

mod common;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const NOBODY: u32 = 65534;

fn is_root() -> bool {
    // SAFETY: no preconditions.
    unsafe { libc::geteuid() == 0 }
}

fn chown(p: &Path, uid: u32) {
    std::os::unix::fs::lchown(p, Some(uid), Some(uid)).unwrap();
}

fn executable(p: &Path, text: &str) {
    std::fs::write(p, text).unwrap();
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// `vo-daemon ARGS` with the runtime directory under `tmp` (no XDG_RUNTIME_DIR).
fn vo_daemon(tmp: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
    c.env("TMPDIR", tmp).env_remove("XDG_RUNTIME_DIR");
    c
}

fn run_args(cam: &Path, m: &Path, out: &Path, idle: &str) -> Vec<std::ffi::OsString> {
    let mut v: Vec<std::ffi::OsString> = vec!["run".into(), "--camera-dir".into(), cam.into()];
    v.extend(["--model".into(), m.into(), "--out".into(), out.into()]);
    v.extend(["--exit-after-idle".into(), idle.into()]);
    v
}

#[test]
fn a_runtime_folder_planted_by_another_user_is_refused_and_nothing_runs() {
    if !is_root() {
        vo_testkit::skip("steering::planted", "needs root to make a folder owned by another user");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 1);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 5, 2), &cam);
    let marker = d.path().join("evil-ran");
    let evil = d.path().join("evil.sh");
    executable(&evil, &format!("#!/bin/sh\ntouch '{}'\n", marker.display()));
    let victim = d.path().join("victim");
    std::fs::write(&victim, b"root's file").unwrap();
    for (case, mode, owner) in [
        ("other owner", 0o777, NOBODY),
        ("open to all", 0o777, 0),
        ("closed but not ours", 0o700, NOBODY),
    ] {
        let tmp = d.path().join(format!("tmp-{}", case.replace(' ', "-")));
        let rt = tmp.join("deepvo-0");
        std::fs::create_dir_all(rt.join("daemons/x/control")).unwrap();
        std::fs::write(
            rt.join("daemons/x/control/1.json"),
            format!(r#"{{"stage":"cnn","implementation":"{}"}}"#, evil.display()),
        )
        .unwrap();
        std::os::unix::fs::symlink(&victim, rt.join("daemons/x/status.json")).unwrap();
        std::fs::set_permissions(&rt, std::fs::Permissions::from_mode(mode)).unwrap();
        chown(&rt, owner);
        let out = d.path().join(format!("{}.txt", case.replace(' ', "-")));
        let o = vo_daemon(&tmp).args(run_args(&cam, &m, &out, "1")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!("{case}: {}", err.lines().last().unwrap_or(""));
        assert_eq!(o.status.code(), Some(1), "{case}: {err}");
        assert!(err.contains("refusing to use it"), "{case}: {err}");
        assert!(
            !out.exists() || std::fs::read(&out).unwrap().is_empty(),
            "{case}: nothing was written"
        );
    }
    // A link in place of the runtime folder is refused the same way.
    let tmp = d.path().join("tmp-link");
    std::fs::create_dir_all(&tmp).unwrap();
    std::os::unix::fs::symlink(d.path(), tmp.join("deepvo-0")).unwrap();
    let o = vo_daemon(&tmp)
        .args(run_args(&cam, &m, &d.path().join("l.txt"), "1"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("symbolic link"));
    assert!(!marker.exists(), "the planted implementation never ran");
    assert_eq!(std::fs::read(&victim).unwrap(), b"root's file");
}

/// Waits until `out` has `n` lines.
fn wait_lines(out: &Path, n: usize, child: &mut std::process::Child) {
    let start = Instant::now();
    while common::lines(out) < n {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress to {n} poses");
        assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The daemon's folder in the runtime directory (from its status file's location).
fn daemon_dir(tmp: &Path, out: &Path) -> PathBuf {
    let rt = tmp.join(format!("deepvo-{}", unsafe { libc::geteuid() }));
    let start = Instant::now();
    loop {
        for e in std::fs::read_dir(rt.join("daemons")).unwrap().flatten() {
            if let Ok(t) = std::fs::read_to_string(e.path().join("status.json"))
                && t.contains(&*out.to_string_lossy())
            {
                return e.path();
            }
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no status file");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn control_requests_from_others_are_refused_and_links_are_not_followed() {
    let d = tempfile::tempdir().unwrap();
    let tmp = d.path().join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    let m = common::model(d.path(), 64, 64, 8, 3);
    let cam = d.path().join("cam");
    let n = 150;
    common::write_frames(&common::drive(128, 64, n, 4), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let marker = d.path().join("evil-ran");
    let evil = d.path().join("evil.sh");
    executable(&evil, &format!("#!/bin/sh\ntouch '{}'\nexit 1\n", marker.display()));
    let victim = d.path().join("victim");
    std::fs::write(&victim, b"keep").unwrap();
    let out = d.path().join("traj.txt");
    let mut child = vo_daemon(&tmp)
        .args(run_args(&cam, &m, &out, "2"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_lines(&out, 20, &mut child);
    let dir = daemon_dir(&tmp, &out);
    // A request another user wrote: only root can put one there (the folder is ours, 0700),
    // so this part needs root. It is made under a hidden name, then renamed into place, so
    // the daemon never sees it before it belongs to nobody.
    if is_root() {
        let hidden = dir.join("control/.planting");
        std::fs::write(
            &hidden,
            format!(r#"{{"stage":"cnn","implementation":"{}"}}"#, evil.display()),
        )
        .unwrap();
        chown(&hidden, NOBODY);
        std::fs::rename(&hidden, dir.join("control/00000000000000000001-1.json")).unwrap();
    } else {
        vo_testkit::skip(
            "steering::control_requests",
            "needs root to write a request as another user",
        );
    }
    // A link where the daemon writes its status: replaced, not followed.
    let st = dir.join("status.json");
    let _ = std::fs::remove_file(&st);
    std::os::unix::fs::symlink(&victim, &st).unwrap();
    let o = common::finish(child, Duration::from_secs(120));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    if is_root() {
        assert!(log.contains("refused") && log.contains("owned by uid 65534"), "{log}");
    }
    assert!(!marker.exists(), "the request's executable never ran");
    assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
    assert!(!std::fs::symlink_metadata(&st).unwrap().file_type().is_symlink());
    common::assert_same_text(&out, &reference);
}

#[test]
fn swaps_that_may_not_run_or_fail_to_start_leave_the_stream_exact() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 5);
    let cam = d.path().join("cam");
    let n = 200;
    common::write_frames(&common::drive(128, 64, n, 6), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let swap = |stage: &str, imp: &Path, wait: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
        c.args(["swap", stage, "--impl"]).arg(imp).arg("--out").arg(&out);
        if !wait {
            c.arg("--no-wait");
        }
        c.output().unwrap()
    };
    // No daemon yet: refused, and nothing is left for the next run to apply.
    let none = swap("cnn", Path::new("reference"), true);
    assert!(!none.status.success(), "a swap with no daemon is refused");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &[]).spawn().unwrap();
    wait_lines(&out, 30, &mut child);
    let writable = d.path().join("open.sh");
    executable(&writable, "#!/bin/sh\nexit 0\n");
    std::fs::set_permissions(&writable, std::fs::Permissions::from_mode(0o777)).unwrap();
    let o = swap("cnn", &writable, true);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("writable by other users"));
    // Starts, then exits at once: the daemon falls back to the implementation it had.
    let broken = d.path().join("broken.sh");
    executable(&broken, "#!/bin/sh\nexit 3\n");
    let o = swap("cnn", &broken, true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("stays on fast"), "{err}");
    // Two swaps back to back, without waiting: both are done, in order.
    let marker = d.path().join("ran.txt");
    let stage = Path::new(env!("CARGO_BIN_EXE_vo-daemon")).with_file_name("vo-stage");
    let wrap = |name: &str| {
        let p = d.path().join(name);
        executable(
            &p,
            &format!(
                "#!/bin/sh\necho {name} >> '{}'\nexec '{}' \"$@\"\n",
                marker.display(),
                stage.display()
            ),
        );
        p
    };
    let (c, l) = (wrap("my-cnn"), wrap("my-lstm"));
    assert!(swap("cnn", &c, false).status.success());
    assert!(swap("lstm", &l, false).status.success());
    let o = common::finish(child, Duration::from_secs(180));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ran = std::fs::read_to_string(&marker).unwrap();
    assert!(
        ran.contains("my-cnn") && ran.contains("my-lstm"),
        "both swaps applied: {ran}"
    );
    let st = common::status(&out);
    let names: Vec<String> = st.stages.iter().map(|s| s.implementation.clone()).collect();
    assert!(
        names.contains(&c.display().to_string()) && names.contains(&l.display().to_string()),
        "{names:?}"
    );
    assert!(
        st.swaps
            .iter()
            .any(|s| s.error.as_deref().is_some_and(|e| e.contains("stays on fast")))
    );
    common::assert_same_text(&out, &reference);
    let frames: Vec<u64> = common::events(&out).iter().map(|e| e.frame).collect();
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
}

#[test]
fn another_user_can_run_after_root() {
    if !is_root() {
        vo_testkit::skip("steering::another_user", "needs root to run as another user");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    // Shared as /tmp is: open to all, sticky (an open folder that is not is refused for --out).
    std::fs::set_permissions(d.path(), std::fs::Permissions::from_mode(0o1777)).unwrap();
    let m = common::model(d.path(), 64, 64, 8, 7);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 8, 8), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    // Root first, in the shared /tmp.
    let tmp = std::env::temp_dir();
    let root_out = d.path().join("root.txt");
    let o = vo_daemon(&tmp)
        .args(run_args(&cam, &m, &root_out, "0.5"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The binaries, where nobody can reach them (the build folder may be closed to others).
    let bin = d.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    let exe = bin.join("vo-daemon");
    let built = Path::new(env!("CARGO_BIN_EXE_vo-daemon"));
    std::fs::copy(built, &exe).unwrap();
    std::fs::copy(built.with_file_name("vo-stage"), bin.join("vo-stage")).unwrap();
    let out = d.path().join("nobody.txt");
    use std::os::unix::process::CommandExt;
    let o = Command::new(&exe)
        .env("TMPDIR", &tmp)
        .env_remove("XDG_RUNTIME_DIR")
        .args(run_args(&cam, &m, &out, "0.5"))
        .uid(NOBODY)
        .gid(NOBODY)
        .output()
        .unwrap();
    assert!(o.status.success(), "as nobody: {}", String::from_utf8_lossy(&o.stderr));
    common::assert_same_text(&out, &reference);
    assert_eq!(
        std::fs::metadata(tmp.join(format!("deepvo-{NOBODY}"))).unwrap().uid(),
        NOBODY
    );
}

#[test]
fn an_error_exit_leaves_no_iceoryx2_folders_behind() {
    let d = tempfile::tempdir().unwrap();
    let tmp = d.path().join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    let m = common::model(d.path(), 64, 64, 8, 9);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 5, 10), &cam);
    let broken = d.path().join("broken-decode");
    executable(&broken, "#!/bin/sh\nexit 4\n");
    let o = vo_daemon(&tmp)
        .args(run_args(&cam, &m, &d.path().join("t.txt"), "1"))
        .arg("--decode-impl")
        .arg(&broken)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("stage decode failed to start"), "{err}");
    let root = tmp.join(format!("deepvo-{}/iceoryx2", unsafe { libc::geteuid() }));
    for sub in ["nodes", "services"] {
        let left: Vec<_> = std::fs::read_dir(root.join(sub))
            .map(|r| r.flatten().map(|e| e.file_name()).collect())
            .unwrap_or_default();
        assert!(left.is_empty(), "{sub} left behind: {left:?}");
    }
}
