//! Several cameras on one daemon (`--camera NAME=DIR ... --out-dir OUT`): one set of three
//! stage processes serves them all, and each camera's trajectory is what `vo-infer` writes on
//! its own folder, byte for byte — with drives of different lengths and seeds, a camera that
//! starts late (its folder does not exist yet when the daemon starts), one with a corrupt
//! file, and a kill -9 of the CNN stage and a swap while they stream.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A camera of the rig: its folder and the trajectory it must get.
struct Cam {
    name: String,
    dir: PathBuf,
    reference: PathBuf,
    /// Frames written only after the daemon has started (the late camera), else empty.
    late: Vec<PathBuf>,
}

/// `count` cameras: camera k has 14 + 5k frames of its own drive; camera 1 starts late (its
/// folder appears after the start), camera 2 has a corrupt file in the middle.
fn rig(root: &Path, model: &Path, count: usize) -> Vec<Cam> {
    (0..count)
        .map(|k| {
            let name = ["front", "rear", "left", "right"][k].to_owned();
            let good = root.join(format!("{name}-good"));
            common::write_frames(&common::drive(192, 64, 14 + 5 * k, 70 + k as u64), &good);
            let reference = root.join(format!("{name}-ref.txt"));
            common::vo_infer(model, &good, &reference);
            let dir = root.join(&name);
            if k != 1 {
                std::fs::create_dir_all(&dir).unwrap();
            }
            let mut late = Vec::new();
            for e in sorted(&good) {
                if k == 1 {
                    late.push(e);
                } else {
                    std::fs::copy(&e, dir.join(e.file_name().unwrap())).unwrap();
                }
            }
            if k == 2 {
                // Named between two good frames: the next good frame pairs with the last good one.
                std::fs::write(dir.join("000006b.png"), b"not a png").unwrap();
            }
            Cam {
                name,
                dir,
                reference,
                late,
            }
        })
        .collect()
}

fn sorted(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v
}

fn daemon(cams: &[Cam], model: &Path, out: &Path) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
    c.arg("run").arg("--model").arg(model).arg("--out-dir").arg(out);
    for cam in cams {
        c.arg("--camera").arg(format!("{}={}", cam.name, cam.dir.display()));
    }
    c.args(["--threads", "2", "--exit-after-idle", "2"])
        .env("RUST_LOG", "debug")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until any camera has `n` poses, failing if the daemon ends first.
fn wait_for_poses(cams: &[Cam], out: &Path, n: usize, child: &mut Child) {
    let start = Instant::now();
    while cams
        .iter()
        .all(|c| common::lines(&out.join(format!("{}.txt", c.name))) < n)
    {
        assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
        assert!(start.elapsed() < Duration::from_secs(120), "no poses");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The late camera's files, written and renamed into its folder at 20 Hz.
fn feed_late(cams: &[Cam]) {
    for cam in cams.iter().filter(|c| !c.late.is_empty()) {
        std::fs::create_dir_all(&cam.dir).unwrap();
        for f in &cam.late {
            let tmp = cam.dir.with_extension("part");
            std::fs::copy(f, &tmp).unwrap();
            std::fs::rename(&tmp, cam.dir.join(f.file_name().unwrap())).unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

fn check(cams: &[Cam], out: &Path) {
    for cam in cams {
        let got = out.join(format!("{}.txt", cam.name));
        assert_eq!(
            std::fs::read_to_string(&got).unwrap(),
            std::fs::read_to_string(&cam.reference).unwrap(),
            "camera {}",
            cam.name
        );
    }
    if let Some(bad) = cams.get(2) {
        let errors = common::errors(&out.join(format!("{}.txt", bad.name)));
        assert!(errors.len() == 1 && errors[0].0 == "000006b.png", "{errors:?}");
    }
}

#[test]
fn each_camera_equals_vo_infer_on_its_folder_with_1_2_and_4_cameras() {
    for count in [1, 2, 4] {
        let d = tempfile::tempdir().unwrap();
        let m = common::model(d.path(), 64, 128, 16, 7);
        let cams = rig(d.path(), &m, count);
        let out = d.path().join("out");
        let mut child = daemon(&cams, &m, &out);
        wait_for_poses(&cams, &out, 3, &mut child);
        let stages = common::children_of(child.id());
        assert_eq!(stages.len(), 3, "{count} camera(s): {stages:?}");
        feed_late(&cams);
        let o = common::finish(child, Duration::from_secs(180));
        let log = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{log}");
        check(&cams, &out);
        if count == 4 {
            // Files of three cameras waited from the start: the LSTM took them together.
            assert!(
                ["of 2 camera(s)", "of 3 camera(s)"].iter().any(|p| log.contains(p)),
                "no batch across cameras: {log}"
            );
        }
    }
}

#[test]
fn kill_9_of_the_cnn_stage_and_a_swap_while_3_cameras_stream_lose_nothing() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 8);
    let cams = rig(d.path(), &m, 3);
    let out = d.path().join("out");
    let mut child = daemon(&cams, &m, &out);
    wait_for_poses(&cams, &out, 6, &mut child);
    let cnn = common::stage_pid(child.id(), "cnn");
    // SAFETY: kill(2) on a child of our child.
    unsafe {
        libc::kill(cnn as i32, libc::SIGKILL);
    }
    // Then a swap of the LSTM stage to an external executable (the built-in one behind a
    // script that records it ran): one drain, every camera's state handed over.
    let marker = d.path().join("ran.txt");
    let script = common::recording_stage(d.path(), "my-lstm", &marker);
    wait_for_poses(&cams, &out, 10, &mut child);
    let sw = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["swap", "lstm", "--impl"])
        .arg(&script)
        .arg("--out")
        .arg(out.join("front.txt"))
        .output()
        .unwrap();
    assert!(sw.status.success(), "{}", String::from_utf8_lossy(&sw.stderr));
    feed_late(&cams);
    let o = common::finish(child, Duration::from_secs(180));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert_eq!(log.matches("restarting the stages").count(), 1, "{log}");
    assert!(std::fs::read_to_string(&marker).unwrap().contains("my-lstm"));
    check(&cams, &out);
    for cam in &cams {
        let ev = common::events(&out.join(format!("{}.txt", cam.name)));
        let frames: Vec<u64> = ev.iter().map(|e| e.frame).collect();
        assert_eq!(frames, (0..ev.len() as u64).collect::<Vec<_>>(), "camera {}", cam.name);
    }
}
