//! One owner per stream and state that survives, written as the attacks: two daemons on one
//! output, kill -9 of the daemon, a ring-buffer camera through stage crashes, a swap and a
//! daemon restart, resumes with another camera or model, damaged or missing state, names of
//! NAME_MAX bytes, a file that arrives out of capture order, a writer that pauses mid-file.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};
use vo_synth::frame_name;

fn alive(pid: u32) -> bool {
    vo_daemon::control::alive(pid)
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

#[test]
fn a_second_daemon_on_one_output_is_refused_and_one_camera_may_feed_two_outputs() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 1);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 120, 2), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.txt");
    let mut first = common::daemon(&cam, &m, &out, 2.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 10, &mut first);
    let second = common::daemon(&cam, &m, &out, 2.0, &[]).output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("another vo-daemon (pid {};", first.id())),
        "{err}"
    );
    // Same camera, another output: allowed, with a status of its own.
    let other = d.path().join("other.txt");
    let third = common::daemon(&cam, &m, &other, 2.0, &[]).output().unwrap();
    assert!(third.status.success(), "{}", String::from_utf8_lossy(&third.stderr));
    let o = common::finish(first, Duration::from_secs(120));
    assert!(o.status.success());
    assert_eq!(text(&out), text(&reference));
    assert_eq!(text(&other), text(&reference));
    let (a, b) = (common::status(&out), common::status(&other));
    assert_ne!(a.pid, b.pid, "each output has its own daemon status");
}

#[test]
fn kill_9_of_the_daemon_takes_its_stages_with_it() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 3);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 200, 4), &cam);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 5.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 10, &mut child);
    let stages = common::children_of(child.id());
    assert_eq!(stages.len(), 3, "three stage processes");
    common::kill9(child.id());
    let _ = child.wait();
    std::thread::sleep(Duration::from_secs(1));
    let left: Vec<u32> = stages.into_iter().filter(|p| alive(*p)).collect();
    assert!(
        left.is_empty(),
        "stages still alive a second after the daemon: {left:?}"
    );
}

#[test]
fn a_ring_buffer_camera_survives_stage_crashes_a_swap_and_a_daemon_restart() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 5);
    let n = 90;
    let keep = d.path().join("all");
    common::write_frames(&common::drive(192, 64, n, 6), &keep);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &keep, &reference);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let out = d.path().join("traj.txt");
    // The camera: a frame every 40 ms by rename; a frame is deleted once its pose is written.
    let feeder = {
        let (cam, keep, out) = (cam.clone(), keep.clone(), out.clone());
        std::thread::spawn(move || {
            let tmp = cam.with_extension("part");
            let mut written = 0;
            let start = Instant::now();
            loop {
                if written < n {
                    std::fs::copy(keep.join(frame_name(written)), &tmp).unwrap();
                    std::fs::rename(&tmp, cam.join(frame_name(written))).unwrap();
                    written += 1;
                }
                let posed = common::lines(&out);
                for k in 0..posed.min(written) {
                    let _ = std::fs::remove_file(cam.join(frame_name(k)));
                }
                if (written == n && posed >= n) || start.elapsed() > Duration::from_secs(200) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(40));
            }
        })
    };
    let marker = d.path().join("ran.txt");
    let wrapper = common::recording_stage(d.path(), "my-cnn", &marker);
    let mut child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    for (what, at) in [("cnn", 12), ("lstm", 24), ("decode", 36)] {
        common::wait_lines(&out, at, &mut child);
        common::kill9(common::stage_pid(child.id(), what));
    }
    common::wait_lines(&out, 48, &mut child);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["swap", "cnn", "--impl"])
        .arg(&wrapper)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    common::wait_lines(&out, 62, &mut child);
    common::kill9(child.id());
    let _ = child.wait();
    // The next run continues from the state folder: the frames it needs were deleted already.
    let child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    let o = common::finish(child, Duration::from_secs(180));
    feeder.join().unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert_eq!(text(&out), text(&reference), "{log}");
    assert!(std::fs::read_to_string(&marker).unwrap().contains("my-cnn"));
}

#[test]
fn a_resume_with_another_camera_or_model_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 7);
    let m2 = d.path().join("m2");
    std::fs::create_dir_all(&m2).unwrap();
    let other_model = common::model(&m2, 64, 64, 8, 8);
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    common::write_frames(&common::drive(128, 64, 6, 9), &a);
    common::write_frames(&common::drive(128, 64, 6, 10), &b);
    let out = d.path().join("traj.txt");
    assert!(
        common::daemon(&a, &m, &out, 0.5, &[])
            .output()
            .unwrap()
            .status
            .success()
    );
    let before = text(&out);
    for (cam, model, want) in [(&b, &m, "camera folder"), (&a, &other_model, "model fingerprint")] {
        let o = common::daemon(cam, model, &out, 0.5, &[]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("belongs to another stream") && err.contains(want), "{err}");
    }
    let o = common::daemon(&a, &m, &out, 0.5, &["--format", "tum"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("pose format"));
    assert_eq!(text(&out), before, "nothing appended");
}

/// Runs the first `k` frames of `all` into `cam`, then the rest, with `damage` between.
fn two_runs(d: &Path, names: &dyn Fn(usize) -> String, damage: &dyn Fn(&Path)) -> (String, String, String) {
    let m = common::model(d, 64, 64, 8, 11);
    let n = 30;
    let dr = common::drive(128, 64, n, 12);
    let cam = d.join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let mut buf = Vec::new();
    for k in 0..n {
        dr.write_png(k, &cam.join(names(k)), &mut buf).unwrap();
    }
    let reference = d.join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let later = d.join("later");
    std::fs::create_dir_all(&later).unwrap();
    for k in 20..n {
        std::fs::rename(cam.join(names(k)), later.join(names(k))).unwrap();
    }
    let out = d.join("traj.txt");
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    damage(&out);
    for k in 20..n {
        std::fs::rename(later.join(names(k)), cam.join(names(k))).unwrap();
    }
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{log}");
    (text(&out), text(&reference), log)
}

#[test]
fn a_deleted_event_log_repeats_no_pose() {
    let d = tempfile::tempdir().unwrap();
    let (got, want, _) = two_runs(d.path(), &|k| frame_name(k), &|out| {
        std::fs::remove_file(out.with_extension("events.jsonl")).unwrap();
    });
    assert_eq!(got, want);
}

#[test]
fn a_row_journaled_but_not_yet_written_is_completed_not_redone() {
    // A kill -9 between a frame's journal entry and its row: the row is appended from the
    // journal, so a ring-buffer camera that deleted nothing yet loses nothing either.
    let d = tempfile::tempdir().unwrap();
    let (got, want, log) = two_runs(d.path(), &|k| frame_name(k), &|out| {
        let t = text(out);
        let keep = t[..t.len() - 1].rfind('\n').map_or(0, |i| i + 1);
        std::fs::write(out, &t[..keep]).unwrap();
    });
    assert!(log.contains("appending the journaled pose of frame 19"), "{log}");
    assert_eq!(got, want);
}

#[test]
fn a_damaged_lstm_state_continues_from_the_last_pose_without_a_gap() {
    let d = tempfile::tempdir().unwrap();
    let (got, want, log) = two_runs(d.path(), &|k| frame_name(k), &|out| {
        let dir = out.with_extension("state").join("lstm");
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            std::fs::write(e.path(), b"{\"frame\": 19, \"state\": garbage").unwrap();
        }
    });
    assert!(log.contains("cannot be used") && log.contains("zero state"), "{log}");
    let (g, w): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
    assert_eq!(g.len(), w.len(), "no pose repeated or skipped");
    assert_eq!(g[..20], w[..20], "the poses written before are kept");
}

#[test]
fn file_names_of_255_bytes_resume() {
    let d = tempfile::tempdir().unwrap();
    let long = |k: usize| format!("{}{k:06}.png", "c".repeat(245));
    assert_eq!(long(1).len(), 255);
    let (got, want, _) = two_runs(d.path(), &long, &|_| {});
    assert_eq!(got, want);
}

#[test]
fn a_trajectory_without_its_state_is_not_continued() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 13);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 5, 14), &cam);
    let out = d.path().join("traj.txt");
    assert!(
        common::daemon(&cam, &m, &out, 0.5, &[])
            .output()
            .unwrap()
            .status
            .success()
    );
    std::fs::remove_file(out.with_extension("state").join("journal.jsonl")).unwrap();
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("has 5 poses but no stream state"), "{err}");
    assert_eq!(common::lines(&out), 5);
}

#[test]
fn a_file_out_of_capture_order_is_refused_by_name_and_a_paused_writer_loses_nothing() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 15);
    let dr = common::drive(128, 64, 12, 16);
    let staging = d.path().join("staging");
    common::write_frames(&dr, &staging);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    for k in 0..6 {
        std::fs::rename(staging.join(frame_name(k)), cam.join(frame_name(k))).unwrap();
    }
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 2.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 6, &mut child);
    // Named before frames already posed: refused with a record, not posed late.
    std::fs::copy(staging.join(frame_name(6)), cam.join("000002b.png")).unwrap();
    // Written in place with a pause four times the settle time in the middle.
    let bytes = std::fs::read(staging.join(frame_name(6))).unwrap();
    {
        use std::io::Write;
        let mut f = std::fs::File::create(cam.join(frame_name(6))).unwrap();
        f.write_all(&bytes[..bytes.len() / 2]).unwrap();
        f.flush().unwrap();
        std::thread::sleep(Duration::from_millis(400));
        f.write_all(&bytes[bytes.len() / 2..]).unwrap();
    }
    for k in 7..12 {
        std::fs::rename(staging.join(frame_name(k)), cam.join(frame_name(k))).unwrap();
    }
    let o = common::finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let errors = common::errors(&out);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0].0, "000002b.png");
    assert!(errors[0].1.contains("out of capture order"), "{errors:?}");
    std::fs::remove_file(cam.join("000002b.png")).unwrap();
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    assert_eq!(text(&out), text(&reference), "every frame posed, in order");
}

#[test]
fn bad_arguments_are_clear_errors_not_panics() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 17);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 3, 18), &cam);
    std::fs::create_dir_all(cam.join("folder.png")).unwrap();
    let out = d.path().join("traj.txt");
    for idle in ["nan", "1e30", "-1"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
            .args(["run", "--camera-dir"])
            .arg(&cam)
            .arg("--model")
            .arg(&m)
            .arg("--out")
            .arg(&out)
            .arg(format!("--exit-after-idle={idle}"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "--exit-after-idle {idle}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("seconds between"));
    }
    let file = cam.join(frame_name(0));
    let o = common::daemon(&file, &m, &out, 1.0, &[]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a directory"));
    let o = common::daemon(&cam, &m, &d.path().join("x.state"), 1.0, &[])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains(".state extension"));
    assert!(!d.path().join("x.state").exists());
    // A directory named like an image gets a record; the frames go on.
    let o = common::daemon(&cam, &m, &out, 0.5, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let errors = common::errors(&out);
    assert!(
        errors.len() == 1 && errors[0].1.contains("not a regular file"),
        "{errors:?}"
    );
    assert_eq!(common::lines(&out), 3);
}

#[test]
fn a_stopped_stage_shows_in_status_and_a_second_signal_forces_the_exit() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 19);
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, 400, 20), &cam);
    let out = d.path().join("traj.txt");
    let mut child = common::daemon(&cam, &m, &out, 30.0, &[]).spawn().unwrap();
    common::wait_lines(&out, 10, &mut child);
    let cnn = common::stage_pid(child.id(), "cnn");
    let stages = common::children_of(child.id());
    // SAFETY: signals to processes we started.
    unsafe { libc::kill(cnn as i32, libc::SIGSTOP) };
    let start = Instant::now();
    while !common::status(&out).stages.iter().any(|s| s.state == "stopped") {
        assert!(start.elapsed() < Duration::from_secs(10), "status never says stopped");
        std::thread::sleep(Duration::from_millis(100));
    }
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the drain waits for the stopped stage"
    );
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = common::finish(child, Duration::from_secs(10));
    assert!(!o.status.success(), "a forced exit is not a clean one");
    assert!(String::from_utf8_lossy(&o.stderr).contains("second termination signal"));
    std::thread::sleep(Duration::from_millis(500));
    assert!(stages.iter().all(|p| !alive(*p)), "no stage left behind");
}
