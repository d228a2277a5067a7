//! Images published on a topic: raw, compressed, several cameras, stages killed.

use super::*;

/// A topic camera fed by Cyclone DDS (`tools/ros2/publish.py`): `compressed` None sends each
/// frame's pixels as rgb8 `Image`s, `Some("png")` the PNG files as `CompressedImage`s; one
/// broken message goes in the middle. The trajectory equals `vo-infer`'s on the PNGs, the
/// broken message is one error record, and every spooled file is gone once posed.
pub(crate) fn topic_camera(tag: &str, compressed: Option<&str>, kill: Option<&str>) {
    let Some(py) = vo_testkit::python_with(&format!("ros2::{tag}"), "cyclonedds") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 53);
    let n = 20;
    let all = d.path().join("all");
    common::write_frames(&common::drive(128, 64, n, 54), &all);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &all, &reference);
    let files: Vec<std::path::PathBuf> = match compressed {
        Some(_) => (0..n).map(|k| all.join(frame_name(k))).collect(),
        None => raw_frames(&all, d.path(), n),
    };
    let outs = d.path().join("outs");
    let Some(ns) = Ns::new(tag) else { return };
    let domain = domain_for(3 + u32::from(compressed.is_some()) + 2 * u32::from(kill.is_some()));
    let source = match compressed {
        Some(_) => "front=ros2-compressed:/cam/image",
        None => "front=ros2:/cam/image_raw",
    };
    let daemon = topic_daemon(&ns, &[source], (&outs, &m), (domain, 6));
    let topic = if compressed.is_some() {
        "/cam/image"
    } else {
        "/cam/image_raw"
    };
    let mut p = publisher(&ns, &py, (topic, domain), &files, compressed);
    let publisher = p.args(["--bad", "5"]).spawn().unwrap();
    if let Some(stage) = kill {
        // kill -9 of a stage while the topic streams: lose and repeat nothing.
        let start = Instant::now();
        while common::lines(&outs.join("front.txt")) < 8 {
            assert!(start.elapsed() < Duration::from_secs(120), "no poses from the topic");
            std::thread::sleep(Duration::from_millis(5));
        }
        let pid = common::stage_pid(daemon.id(), stage);
        // SAFETY: kill(2) on a stage of the daemon we started.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    let published = publisher.wait_with_output().unwrap();
    assert!(
        published.status.success(),
        "{}",
        String::from_utf8_lossy(&published.stderr)
    );
    let o = common::finish(daemon, Duration::from_secs(120));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert_eq!(
        log.matches("restarting the stages").count(),
        usize::from(kill.is_some()),
        "{log}"
    );
    let want = if compressed.is_some() { "tiff" } else { "truncated" };
    check_front(&outs, &reference, want);
}

/// The front camera's trajectory is the reference's, with one error record naming `want`,
/// and its spool is empty.
fn check_front(outs: &Path, reference: &Path, want: &str) {
    let out = outs.join("front.txt");
    common::assert_same_text(&out, reference);
    let errors = common::errors(&out);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].1.contains(want), "{errors:?}");
    let left: Vec<_> = std::fs::read_dir(outs.join("front.spool"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert!(left.is_empty(), "spooled files left: {left:?}");
}

/// `vo-daemon run` in namespace `ns` on `cameras` into `outs` with model `m`, in DDS domain
/// `domain`, exiting after `idle` seconds without an image.
fn topic_daemon(
    ns: &Ns,
    cameras: &[&str],
    (outs, m): (&Path, &Path),
    (domain, idle): (u32, u32),
) -> std::process::Child {
    let mut c = in_ns(&ns.0, env!("CARGO_BIN_EXE_vo-daemon"));
    c.arg("run");
    for cam in cameras {
        c.args(["--camera", cam]);
    }
    c.arg("--out-dir")
        .arg(outs)
        .arg("--model")
        .arg(m)
        .args(["--exit-after-idle", &idle.to_string()])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// `tools/ros2/publish.py` in namespace `ns`: `files` on `topic` of DDS domain `domain`, as
/// rgb8 `Image`s or (`compressed`) as the files' bytes in `CompressedImage`s.
pub(crate) fn publisher(
    ns: &Ns,
    py: &Path,
    (topic, domain): (&str, u32),
    files: &[PathBuf],
    compressed: Option<&str>,
) -> Command {
    let mut p = in_ns(&ns.0, py);
    p.arg(vo_testkit::root().join("tools/ros2/publish.py"))
        .args(["--topic", topic, "--width", "128", "--height", "64", "--domain"])
        .arg(domain.to_string())
        .arg("--files")
        .args(files)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(c) = compressed {
        p.args(["--compressed", c]);
    }
    p
}

/// `n` frames of drive `seed` as jpeg files in `dir` (what a jpeg publisher sends as they are).
fn jpeg_frames(dir: &Path, work: &Path, seed: u64, n: usize) {
    std::fs::create_dir_all(dir).unwrap();
    let png = work.join(format!("png-{seed}"));
    common::write_frames(&common::drive(128, 64, n, seed), &png);
    for k in 0..n {
        let name = frame_name(k).replace(".png", ".jpg");
        image::open(png.join(frame_name(k)))
            .unwrap()
            .to_rgb8()
            .save(dir.join(name))
            .unwrap();
    }
}

#[test]
pub(crate) fn rgb8_images_from_a_topic_are_posed_as_vo_infer_poses_their_pngs() {
    topic_camera("raw_topic", None, None);
}

#[test]
pub(crate) fn kill_9_of_the_cnn_and_of_the_lstm_while_a_topic_streams_lose_nothing() {
    topic_camera("topic_cnn_crash", None, Some("cnn"));
    topic_camera("topic_lstm_crash", Some("png"), Some("lstm"));
}

#[test]
pub(crate) fn png_compressed_images_from_a_topic_are_posed_the_same() {
    topic_camera("compressed_topic", Some("png"), None);
}

/// Two topic cameras (rgb8 `Image` and jpeg `CompressedImage`) beside a folder camera, one
/// set of stages: each trajectory is `vo-infer`'s on that camera's own files.
#[test]
pub(crate) fn two_topic_cameras_beside_a_folder_camera() {
    let Some(py) = vo_testkit::python_with("ros2::three_cameras", "cyclonedds") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 57);
    let n = 15;
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    common::write_frames(&common::drive(128, 64, n, 58), &a);
    common::write_frames(&common::drive(128, 64, n, 59), &c);
    jpeg_frames(&b, d.path(), 60, n);
    let refs: Vec<std::path::PathBuf> = [&a, &b, &c]
        .iter()
        .enumerate()
        .map(|(i, dir)| {
            let r = d.path().join(format!("ref{i}.txt"));
            common::vo_infer(&m, dir, &r);
            r
        })
        .collect();
    let raw = raw_frames(&a, d.path(), n);
    let jpgs: Vec<std::path::PathBuf> = (0..n).map(|k| b.join(frame_name(k).replace(".png", ".jpg"))).collect();
    // The folder camera is copied in while the topics stream.
    let cam_c = d.path().join("cam-c");
    let outs = d.path().join("outs");
    let Some(ns) = Ns::new("three_cameras") else { return };
    let domain = domain_for(7);
    let folder = format!("c={}", cam_c.display());
    let cameras = ["a=ros2:/cam/a", "b=ros2-compressed:/cam/b", folder.as_str()];
    let daemon = topic_daemon(&ns, &cameras, (&outs, &m), (domain, 6));
    let pa = publisher(&ns, &py, ("/cam/a", domain), &raw, None).spawn().unwrap();
    let pb = publisher(&ns, &py, ("/cam/b", domain), &jpgs, Some("jpeg"))
        .spawn()
        .unwrap();
    std::fs::create_dir_all(&cam_c).unwrap();
    for k in 0..n {
        std::fs::copy(c.join(frame_name(k)), cam_c.join(frame_name(k))).unwrap();
    }
    for p in [pa, pb] {
        let o = p.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = common::finish(daemon, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (name, r) in ["a", "b", "c"].iter().zip(&refs) {
        common::assert_same_text(&outs.join(format!("{name}.txt")), r);
    }
}

/// kill -9 of the daemon (and its stages) while a topic streams, then a restart: nothing
/// is posed twice; what was published while it was down is simply not seen.
#[test]
pub(crate) fn kill_9_of_the_daemon_with_a_topic_camera_duplicates_nothing() {
    let Some(py) = vo_testkit::python_with("ros2::daemon_kill", "cyclonedds") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 61);
    let n = 60;
    let all = d.path().join("all");
    common::write_frames(&common::drive(128, 64, n, 62), &all);
    let raw = raw_frames(&all, d.path(), n);
    let outs = d.path().join("outs");
    let out = outs.join("front.txt");
    let Some(ns) = Ns::new("daemon_kill") else { return };
    let domain = domain_for(8);
    let daemon = || topic_daemon(&ns, &["front=ros2:/cam/k"], (&outs, &m), (domain, 5));
    let mut first = daemon();
    let publisher = in_ns(&ns.0, &py)
        .arg(vo_testkit::root().join("tools/ros2/publish.py"))
        .args([
            "--topic", "/cam/k", "--width", "128", "--height", "64", "--rate", "10", "--domain",
        ])
        .arg(domain.to_string())
        .arg("--files")
        .args(&raw)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while common::lines(&out) < 10 {
        if first.try_wait().unwrap().is_some() {
            let o = first.wait_with_output().unwrap();
            panic!("the daemon ended early: {}", String::from_utf8_lossy(&o.stderr));
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no poses from the topic");
        std::thread::sleep(Duration::from_millis(5));
    }
    let kids = common::children_of(first.id());
    common::kill9(first.id());
    kids.into_iter().for_each(common::kill9);
    let _ = first.wait();
    let second = daemon();
    let o = publisher.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::finish(second, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev = common::events(&out);
    let poses: Vec<&str> = ev
        .iter()
        .filter(|e| e.pose().is_some())
        .map(|e| e.file.as_str())
        .collect();
    let unique: std::collections::HashSet<&str> = poses.iter().copied().collect();
    assert_eq!(unique.len(), poses.len(), "a frame posed twice: {poses:?}");
    assert_eq!(common::lines(&out), poses.len(), "one row per posed frame");
    let frames: Vec<u64> = ev.iter().map(|e| e.frame).collect();
    assert!(frames.windows(2).all(|w| w[1] == w[0] + 1), "{frames:?}");
    assert!(
        poses.len() > 10 && poses.len() <= n,
        "{} posed of {n} sent",
        poses.len()
    );
}
