//! The pipeline with real processes: vo-daemon spawns vo-stage decode, cnn and lstm, which talk
//! over iceoryx2. Checked against `vo-infer` (the in-process reference) byte for byte.

mod common;

use common::{daemon, drive, finish, vo_infer};
use std::path::Path;
use std::time::{Duration, Instant};

fn model(dir: &Path) -> std::path::PathBuf {
    common::model(dir, 64, 128, 16, 11)
}

/// A scratch folder with the test model and an empty camera folder `cam`.
fn scratch() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path());
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    (d, m, cam)
}

#[test]
fn live_feed_at_10_hz_by_rename_and_slow_writes() {
    let (d, m, cam) = scratch();
    let n = 30;
    let dr = drive(192, 64, n, 22);
    let out = d.path().join("traj.txt");
    let child = daemon(&cam, &m, &out, 2.5, &["--settle-ms", "300"]).spawn().unwrap();
    let mut buf = Vec::new();
    let staging = d.path().join("staging");
    std::fs::create_dir_all(&staging).unwrap();
    let t0 = Instant::now();
    for k in 0..n {
        let name = vo_synth::frame_name(k);
        let tmp = staging.join(&name);
        dr.write_png(k, &tmp, &mut buf).unwrap();
        if k % 2 == 0 {
            // Write-then-rename: the file appears complete.
            std::fs::rename(&tmp, cam.join(&name)).unwrap();
        } else {
            // Written slowly in place: the reader must wait for a stable size.
            let bytes = std::fs::read(&tmp).unwrap();
            use std::io::Write;
            let mut f = std::fs::File::create(cam.join(&name)).unwrap();
            let half = bytes.len() / 2;
            f.write_all(&bytes[..half]).unwrap();
            f.flush().unwrap();
            std::thread::sleep(Duration::from_millis(40));
            f.write_all(&bytes[half..]).unwrap();
        }
        let next = t0 + Duration::from_millis(100 * (k as u64 + 1));
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let o = finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    let got = std::fs::read_to_string(&out).unwrap();
    assert_eq!(got.lines().count(), n, "one pose per frame");
    assert_eq!(
        got,
        std::fs::read_to_string(&reference).unwrap(),
        "in order, same numbers"
    );
    let lat: Vec<f64> = common::events(&out)
        .iter()
        .map(|e| e.pose().unwrap().latency_ms)
        .collect();
    println!(
        "file arrival → pose written: max {:.0} ms",
        lat.iter().cloned().fold(0.0, f64::max)
    );
}

#[test]
fn a_file_still_being_written_is_not_overtaken_by_later_ones() {
    // 000001 is written in place over ≈ 1 s (pauses a sixth of the settle time) while
    // 000002 and 000003 are renamed into place: they are complete first, but capture order
    // is name order, so they wait for 000001.
    let (d, m, cam) = scratch();
    let dr = drive(192, 64, 5, 23);
    let staging = d.path().join("staging");
    common::write_frames(&dr, &staging);
    let name = vo_synth::frame_name;
    let out = d.path().join("traj.txt");
    let child = daemon(&cam, &m, &out, 1.5, &["--settle-ms", "300"]).spawn().unwrap();
    std::fs::rename(staging.join(name(0)), cam.join(name(0))).unwrap();
    let slow = std::fs::read(staging.join(name(1))).unwrap();
    let mut f = std::fs::File::create(cam.join(name(1))).unwrap();
    let chunks = 20;
    for (i, part) in slow.chunks(slow.len().div_ceil(chunks)).enumerate() {
        use std::io::Write;
        f.write_all(part).unwrap();
        f.flush().unwrap();
        if i == 2 {
            std::fs::rename(staging.join(name(2)), cam.join(name(2))).unwrap();
        }
        if i == 6 {
            std::fs::rename(staging.join(name(3)), cam.join(name(3))).unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(f);
    std::fs::rename(staging.join(name(4)), cam.join(name(4))).unwrap();
    let o = finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    let files: Vec<String> = common::events(&out).iter().map(|e| e.file.clone()).collect();
    assert_eq!(files, (0..5).map(name).collect::<Vec<_>>(), "poses in name order");
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
}

#[test]
fn bad_files_give_one_error_record_each_and_the_stream_goes_on() {
    let (d, m, cam) = scratch();
    let good = d.path().join("good");
    std::fs::create_dir_all(&good).unwrap();
    let dr = drive(192, 64, 12, 23);
    let mut buf = Vec::new();
    for k in 0..dr.len() {
        dr.write_png(k, &good.join(vo_synth::frame_name(k)), &mut buf).unwrap();
        std::fs::copy(
            good.join(vo_synth::frame_name(k)),
            cam.join(format!("{:06}.png", 2 * k)),
        )
        .unwrap();
    }
    let png = std::fs::read(good.join("000003.png")).unwrap();
    let bad = [
        ("000003.png", png[..png.len() / 2].to_vec()),
        ("000007.png", Vec::new()),
        ("000011.png", b"not an image at all".to_vec()),
        ("000013.jpg", vec![0xFF, 0xD8, 0xFF, 0x00, 0x13, 0x37]),
    ];
    for (name, bytes) in &bad {
        std::fs::write(cam.join(name), bytes).unwrap();
    }
    // Same good files under the names they have in `cam`, for the reference run.
    let good_named = d.path().join("good_named");
    std::fs::create_dir_all(&good_named).unwrap();
    for k in 0..dr.len() {
        std::fs::copy(
            good.join(vo_synth::frame_name(k)),
            good_named.join(format!("{:06}.png", 2 * k)),
        )
        .unwrap();
    }
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &good_named, &reference);
    let out = d.path().join("traj.txt");
    let o = finish(
        daemon(&cam, &m, &out, 1.5, &[]).spawn().unwrap(),
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
    let errors = common::errors(&out);
    assert_eq!(errors.len(), bad.len(), "{errors:?}");
    for (name, _) in &bad {
        let (_, e) = errors
            .iter()
            .find(|(f, _)| f == name)
            .unwrap_or_else(|| panic!("no record for {name}"));
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn max_batch_1_answers_every_frame_alone_with_the_same_digits() {
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path());
    let cam = d.path().join("cam");
    common::write_frames(&drive(192, 64, 20, 5), &cam);
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    for (max, want) in [("1", 1), ("3", 3)] {
        let out = d.path().join(format!("traj-{max}.txt"));
        let child = daemon(&cam, &m, &out, 1.0, &["--max-batch", max]).spawn().unwrap();
        let o = finish(child, Duration::from_secs(120));
        assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            std::fs::read_to_string(&reference).unwrap()
        );
        let biggest = common::events(&out)
            .iter()
            .filter_map(|e| e.pose().map(|p| p.lstm_batch))
            .max()
            .unwrap();
        assert_eq!(biggest, want, "--max-batch {max}");
    }
}

#[test]
fn missing_camera_dir_or_model_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path());
    let o = daemon(&d.path().join("nope"), &m, &d.path().join("t.txt"), 1.0, &[])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("camera directory")
            && String::from_utf8_lossy(&o.stderr).contains("nope")
    );
    let o = daemon(d.path(), &d.path().join("no-model"), &d.path().join("t.txt"), 1.0, &[])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no-model"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn kitti06_clip_when_present() {
    let Some(data) = vo_testkit::shared_data("kitti06_clip_when_present") else {
        return;
    };
    let data = data.join("kitti06-clip/image_l");
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path());
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &data, &reference);
    let out = d.path().join("traj.txt");
    let o = finish(
        daemon(&data, &m, &out, 1.5, &[]).spawn().unwrap(),
        Duration::from_secs(180),
    );
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    let got = std::fs::read_to_string(&out).unwrap();
    assert_eq!(got.lines().count(), 51);
    assert_eq!(got, std::fs::read_to_string(&reference).unwrap());
}

/// Idle means idle: the LSTM stage of this model takes far longer to load (≈ 380 MB of
/// weights) than the 0.1 s idle time, and the files are in the folder before the start; every
/// file still gets its pose, because the idle clock runs in decode, from when the pipeline
/// takes files, and only while nothing is waiting.
#[test]
fn a_model_slower_to_load_than_the_idle_time_still_poses_every_waiting_file() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 2500, 31);
    let cam = d.path().join("cam");
    common::write_frames(&drive(192, 64, 30, 32), &cam);
    let t0 = Instant::now();
    vo_engine::load_lstm(&m).unwrap();
    println!(
        "the LSTM alone loads in {:.2} s; idle time 0.1 s",
        t0.elapsed().as_secs_f64()
    );
    let out = d.path().join("traj.txt");
    let o = finish(
        daemon(&cam, &m, &out, 0.1, &[]).spawn().unwrap(),
        Duration::from_secs(300),
    );
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    assert_eq!(common::lines(&out), 30, "every file posed");
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
}

#[test]
fn tum_rows_in_ros_axes_are_the_same_trajectory() {
    let (d, m, cam) = scratch();
    common::write_frames(&drive(192, 64, 12, 31), &cam);
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    let out = d.path().join("traj.tum");
    let o = finish(
        daemon(&cam, &m, &out, 1.0, &["--format", "tum", "--frame", "ros"])
            .spawn()
            .unwrap(),
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = vo_io::poses::read_tum(&out).unwrap();
    let want = vo_io::poses::read_kitti(&reference).unwrap().poses;
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        let back = vo_io::geometry::Axes::Ros.to_camera(&g.to_se3());
        let err = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| (back.r[i][j] - w.r[i][j]).abs())
            .chain((0..3).map(|i| (back.t[i] - w.t[i]).abs()))
            .fold(0.0, f64::max);
        assert!(err < 1e-9, "{err}");
    }
    // The car drives forward: camera z, which ROS calls x.
    let last = got.last().unwrap().to_se3();
    let cam_last = want.last().unwrap();
    assert_eq!(
        (last.t[0], last.t[1], last.t[2]),
        (cam_last.t[2], -cam_last.t[0], -cam_last.t[1])
    );
    // KITTI rows are camera axes by definition.
    let k = daemon(&cam, &m, &d.path().join("k.txt"), 0.5, &["--frame", "ros"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&k.stderr).contains("--frame ros is for --format tum"));
}
