//! What another local user plants, written as the attacks, with a real second user (`nobody`
//! through `setpriv`; these need root, as CI is): a swap path through that user's link or
//! folder, and a state folder planted where root writes its trajectory.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn is_root() -> bool {
    // SAFETY: no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Runs `script` in `sh` as nobody.
fn as_nobody(script: &str) {
    let o = Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "sh", "-c", script])
        .output()
        .expect("setpriv (util-linux)");
    assert!(
        o.status.success(),
        "as nobody: {script}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn open_dir(p: &Path, mode: u32) {
    std::fs::create_dir_all(p).unwrap();
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

#[test]
fn a_swap_path_through_another_users_link_or_folder_is_refused() {
    if !is_root() {
        vo_testkit::skip("planted::swap_path", "needs root to act as a second user");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    open_dir(d.path(), 0o755);
    let m = common::model(d.path(), 64, 64, 8, 41);
    let cam = d.path().join("cam");
    let n = 150;
    common::write_frames(&common::drive(128, 64, n, 42), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    // A wrapper of root's, in root's folder: fine to run as it is.
    let bin = d.path().join("bin");
    open_dir(&bin, 0o755);
    let marker = d.path().join("ran.txt");
    let wrapper = common::recording_stage(&bin, "root-lstm", &marker);
    // x's home, and x's link in it to root's wrapper; root's link to x's link (x could
    // point it at x's own script at any time).
    let home = d.path().join("home-x");
    open_dir(&home, 0o755);
    std::os::unix::fs::lchown(&home, Some(65534), Some(65534)).unwrap();
    as_nobody(&format!("ln -s '{}' '{}/chain2'", wrapper.display(), home.display()));
    std::os::unix::fs::symlink(home.join("chain2"), bin.join("chain1")).unwrap();
    // A link owned by x in root's folder (as if x had made it before the folder was closed).
    std::os::unix::fs::symlink(&wrapper, bin.join("theirs")).unwrap();
    std::os::unix::fs::lchown(bin.join("theirs"), Some(65534), Some(65534)).unwrap();

    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 20, &mut child);
    let swap = |imp: &Path| {
        Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
            .args(["swap", "lstm", "--impl"])
            .arg(imp)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = swap(&bin.join("chain1"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("home-x is a folder owned by uid 65534"), "{err}");
    let o = swap(&bin.join("theirs"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("theirs is a link owned by uid 65534"), "{err}");
    // Root's wrapper by a path of root's: accepted, and run by that canonical path.
    let o = swap(&bin.join("root-lstm"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&marker).unwrap().trim(), "root-lstm");
    common::assert_same_text(&out, &reference);
}

#[test]
fn an_output_another_user_could_plant_or_swap_is_refused() {
    if !is_root() {
        vo_testkit::skip("planted::out", "needs root to act as a second user");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    open_dir(d.path(), 0o755);
    let m = common::model(d.path(), 64, 64, 8, 43);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 5, 44), &cam);
    let run = |out: &Path| common::daemon(&cam, &m, out, 0.5, &[]).output().unwrap();
    let refused = |out: &Path, why: &str| {
        let o = run(out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(why) && err.contains("another user may have planted it"),
            "{err}"
        );
        assert!(!out.exists(), "nothing written to {}", out.display());
    };
    // A folder open to all without the sticky bit: others could swap our files at any time.
    let open = d.path().join("open");
    open_dir(&open, 0o777);
    refused(&open.join("traj.txt"), "not sticky");

    // Sticky and open (as /tmp): x plants traj.state/ with a journal row and links into a
    // root-only folder.
    let shared = d.path().join("shared");
    open_dir(&shared, 0o1777);
    let secret = d.path().join("root-only");
    open_dir(&secret, 0o700);
    std::fs::write(secret.join("000000000007"), b"root's").unwrap();
    as_nobody(&format!(
        "cd '{}' && mkdir -m 777 traj.state && ln -s '{}' traj.state/frames && ln -s '{}' traj.state/lstm && echo '{{\"frame\":0,\"file\":\"000000.png\",\"posed\":true,\"poses\":1,\"errors\":0,\"context\":0,\"row\":\"1 0 0 666 0 1 0 0 0 0 1 0\"}}' > traj.state/journal.jsonl",
        shared.display(),
        secret.display(),
        secret.display()
    ));
    refused(&shared.join("traj.txt"), "owned by uid 65534");
    assert_eq!(std::fs::read(secret.join("000000000007")).unwrap(), b"root's");
    assert_eq!(std::fs::read_dir(&secret).unwrap().count(), 1);

    // A state folder of ours with a link inside it.
    let mine = d.path().join("mine");
    open_dir(&mine, 0o755);
    std::fs::create_dir(mine.join("traj.state")).unwrap();
    std::os::unix::fs::symlink(&secret, mine.join("traj.state/frames")).unwrap();
    refused(&mine.join("traj.txt"), "a symbolic link in a state folder");

    // Where nobody else can plant anything: it runs.
    let o = run(&shared.join("root.txt"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(common::lines(&shared.join("root.txt")), 5);
}

/// iceoryx2's management segment: closed to others once a daemon ran, and one planted by
/// another user under this user's name is refused with its path (not a 60 s hang).
#[test]
fn the_shared_memory_segment_is_ours_alone() {
    if !is_root() {
        vo_testkit::skip("planted::segment", "needs root to act as a second user");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    open_dir(d.path(), 0o755);
    let m = common::model(d.path(), 64, 64, 8, 45);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 3, 46), &cam);
    // nobody's daemon: its own binaries, where nobody can reach them, its own runtime folder.
    let bin = d.path().join("bin");
    open_dir(&bin, 0o755);
    let built = Path::new(env!("CARGO_BIN_EXE_vo-daemon"));
    std::fs::copy(built, bin.join("vo-daemon")).unwrap();
    std::fs::copy(built.with_file_name("vo-stage"), bin.join("vo-stage")).unwrap();
    let outs = d.path().join("outs");
    open_dir(&outs, 0o1777);
    let tmp = d.path().join("tmp");
    open_dir(&tmp, 0o1777);
    let run = |out: &str| {
        use std::os::unix::process::CommandExt;
        Command::new(bin.join("vo-daemon"))
            .args(["run", "--camera-dir"])
            .arg(&cam)
            .arg("--model")
            .arg(&m)
            .arg("--out")
            .arg(outs.join(out))
            .args(["--exit-after-idle", "0.5"])
            .env("TMPDIR", &tmp)
            .env_remove("XDG_RUNTIME_DIR")
            .uid(65534)
            .gid(65534)
            .output()
            .unwrap()
    };
    let o = run("a.txt");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let segs: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with("iox2_deepvo65534_") && n.ends_with(".global_mgmt")
        })
        .collect();
    assert!(!segs.is_empty(), "nobody's segment");
    use std::os::unix::fs::MetadataExt;
    for s in &segs {
        assert_eq!(std::fs::metadata(s).unwrap().mode() & 0o777, 0o600, "{}", s.display());
    }
    // Planted: the same name, another owner, 8 bytes of junk.
    for s in &segs {
        std::fs::remove_file(s).unwrap();
        std::fs::write(s, b"\xff\xff\xff\xff\xff\xff\xff\xff").unwrap();
        std::os::unix::fs::lchown(s, Some(1), Some(1)).unwrap();
    }
    let o = run("b.txt");
    let err = String::from_utf8_lossy(&o.stderr);
    for s in &segs {
        let _ = std::fs::remove_file(s);
    }
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("management segment") && err.contains("owned by uid 1"),
        "{err}"
    );
}
