//! The daemon on a ROS 2 network, against an independent peer: Eclipse Cyclone DDS from
//! Python (`tools/ros2/listen.py`, the DDS ROS 2 ships as rmw_cyclonedds) subscribes to our
//! `nav_msgs/msg/Odometry` and `/tf` with ROS 2's naming. Every pose received equals
//! `vo-infer`'s on the same frames (in ROS axes, ≤ 1e-6 through the quaternion), stamps are
//! the frames' capture times, counts and frame ids as configured. Once on one host, once with
//! the daemon and the listener in two network namespaces joined by a veth pair. Every DDS
//! participant of these tests runs in a network namespace the test made (loopback only, or
//! the veth pair), so no discovery traffic leaves links they made; they need root, as CI has.
#![cfg(feature = "ros2")]

mod common;

use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, UNIX_EPOCH};
use vo_io::Se3;
use vo_io::geometry::{Axes, Quat};
use vo_synth::frame_name;

#[derive(serde::Deserialize, Debug)]
struct Received {
    kind: String,
    stamp_ns: u64,
    frame_id: String,
    child_frame_id: String,
    t: [f64; 3],
    q: [f64; 4],
    #[serde(default)]
    cov0: Option<f64>,
}

/// Starts the listener in namespace `ns`; the caller waits for its `matched`.
fn listener(py: &Path, out: &Path, count: usize, domain: u32, ns: &str) -> (Child, std::process::ChildStdout) {
    let script = vo_testkit::root().join("tools/ros2/listen.py");
    let mut c = in_ns(ns, py);
    c.arg(script)
        .args(["--odom-topic", "/vo/odom", "--tf", "--timeout", "150", "--count"])
        .arg(count.to_string())
        .arg("--domain")
        .arg(domain.to_string())
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped());
    let mut child = c.spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    (child, stdout)
}

fn wait_line(stdout: std::process::ChildStdout, want: &str) -> std::io::BufReader<std::process::ChildStdout> {
    let mut r = std::io::BufReader::new(stdout);
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            r.read_line(&mut line).unwrap() > 0,
            "the listener ended before {want:?}"
        );
        if line.trim() == want {
            return r;
        }
    }
}

/// Whether a message's position `t` and quaternion `q` are the camera-axes pose `row` in ROS
/// axes, to 1e-6 (q and -q are the same rotation).
fn is_pose(t: [f64; 3], q: [f64; 4], row: &Se3) -> bool {
    let want = Axes::Ros.from_camera(row);
    let w = Quat::from_matrix(&want.r);
    let dt = (0..3).map(|i| (t[i] - want.t[i]).abs()).fold(0.0, f64::max);
    let worst = |v: [f64; 4]| v.iter().map(|c| c.abs()).fold(0.0, f64::max);
    let dq = worst([q[0] - w.x, q[1] - w.y, q[2] - w.z, q[3] - w.w]).min(worst([
        q[0] + w.x,
        q[1] + w.y,
        q[2] + w.z,
        q[3] + w.w,
    ]));
    dt <= 1e-6 && dq <= 1e-6
}

/// A DDS domain of test `slot`'s own (ROS_DOMAIN_ID 10..100), so the tests of this binary,
/// which run in parallel, never meet, and two runs of it rarely do.
fn domain_for(slot: u32) -> u32 {
    10 * slot + std::process::id() % 10
}

/// Frames `0..n` of `dir` as raw rgb8 files (what an `Image` publisher sends).
fn raw_frames(dir: &Path, work: &Path, n: usize) -> Vec<std::path::PathBuf> {
    (0..n)
        .map(|k| {
            let p = work.join(format!("{k}.rgb"));
            std::fs::write(&p, image::open(dir.join(frame_name(k))).unwrap().to_rgb8().into_raw()).unwrap();
            p
        })
        .collect()
}

fn mtime_ns(p: &Path) -> u64 {
    std::fs::metadata(p)
        .unwrap()
        .modified()
        .unwrap()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// One run: frames into an empty camera folder once the listener matched, then the checks.
/// `netns`: the daemon's namespace and the listener's (the same one for one host).
fn run_against_listener(tag: &str, netns: (&str, &str)) {
    let Some(py) = vo_testkit::python_with(&format!("ros2::{tag}"), "cyclonedds") else {
        return;
    };
    let two_hosts = netns.0 != netns.1;
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 51);
    let n = 25;
    let all = d.path().join("all");
    common::write_frames(&common::drive(128, 64, n, 52), &all);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &all, &reference);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let out = d.path().join("traj.txt");
    let got = d.path().join("received.jsonl");
    // A domain of this test's own, so parallel runs and other tests do not meet.
    let domain = domain_for(if two_hosts { 2 } else { 1 });
    let mut daemon = in_ns(netns.0, env!("CARGO_BIN_EXE_vo-daemon"));
    daemon
        .args(["run", "--camera-dir"])
        .arg(&cam)
        .arg("--model")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .args(["--exit-after-idle", "4", "--ros2-odom", "/vo/odom", "--ros2-tf"])
        .args(["--ros2-frames", "odom,cam0"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stderr(Stdio::piped());
    let daemon = daemon.spawn().unwrap();
    let (mut peer, stdout) = listener(&py, &got, n, domain, netns.1);
    let _rest = wait_line(stdout, "matched");
    for k in 0..n {
        let tmp = cam.join(format!(".{}", frame_name(k)));
        std::fs::copy(all.join(frame_name(k)), &tmp).unwrap();
        std::fs::rename(&tmp, cam.join(frame_name(k))).unwrap();
    }
    let o = common::finish(daemon, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let start = Instant::now();
    while peer.try_wait().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(60), "the listener did not finish");
        std::thread::sleep(Duration::from_millis(50));
    }
    let received: Vec<Received> = std::fs::read_to_string(&got)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    check(&received, &reference, &cam, n);
}

fn check(received: &[Received], reference: &Path, cam: &Path, n: usize) {
    let rows = vo_io::poses::read_kitti(reference).unwrap().poses;
    for kind in ["odom", "tf"] {
        let msgs: Vec<&Received> = received.iter().filter(|r| r.kind == kind).collect();
        assert_eq!(msgs.len(), n, "{kind} messages");
        for (k, (m, row)) in msgs.iter().zip(&rows).enumerate() {
            assert!(is_pose(m.t, m.q, row), "{kind} {k}: {m:?} vs {row:?}");
            assert_eq!(m.stamp_ns, mtime_ns(&cam.join(frame_name(k))), "{kind} {k} stamp");
            assert_eq!((m.frame_id.as_str(), m.child_frame_id.as_str()), ("odom", "cam0"));
        }
        if kind == "odom" {
            assert!(msgs.iter().all(|m| m.cov0 == Some(-1.0)), "covariance marked unknown");
        }
    }
}

#[test]
fn odometry_and_tf_reach_a_cyclone_dds_peer_equal_to_vo_infer() {
    let Some(ns) = Ns::new("one_host") else { return };
    run_against_listener("one_host", (&ns.0, &ns.0));
}

/// Two network namespaces joined by a veth pair (addresses on that link only), the daemon
/// in one and the listener in the other: DDS discovery across the link.
#[test]
fn the_listener_on_another_host() {
    if !is_root("two_hosts") {
        return;
    }
    let tag = format!("vo{}", std::process::id() % 100_000);
    let net = Netns::new(&tag);
    run_against_listener("two_hosts", (&net.a, &net.b));
}

/// Two namespaces `TAG-a`, `TAG-b` and a veth pair 10.213.0.1/30 ↔ .2 between them (multicast
/// routed over it, for DDS discovery), deleted when dropped.
struct Netns {
    a: String,
    b: String,
}

fn ip(args: &[&str]) {
    let o = Command::new("ip").args(args).output().expect("ip (iproute2)");
    assert!(
        o.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

impl Netns {
    fn new(tag: &str) -> Self {
        let (a, b) = (format!("{tag}-a"), format!("{tag}-b"));
        let net = Netns {
            a: a.clone(),
            b: b.clone(),
        };
        ip(&["netns", "add", &a]);
        ip(&["netns", "add", &b]);
        let (va, vb) = (format!("{tag}a"), format!("{tag}b"));
        ip(&[
            "link", "add", &va, "netns", &a, "type", "veth", "peer", "name", &vb, "netns", &b,
        ]);
        for (ns, dev, addr) in [(&a, &va, "10.213.0.1/30"), (&b, &vb, "10.213.0.2/30")] {
            ip(&["-n", ns, "addr", "add", addr, "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up", "multicast", "on"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", dev]);
        }
        net
    }
}

fn is_root(tag: &str) -> bool {
    // SAFETY: no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !root {
        vo_testkit::skip(
            &format!("ros2::{tag}"),
            "needs root to make the network namespace DDS stays in",
        );
    }
    root
}

/// `program` run inside namespace `ns`.
fn in_ns(ns: &str, program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", ns]).arg(program);
    c
}

/// A namespace of one test's own with loopback only (multicast routed over it), so DDS
/// discovery and data between the daemon and the peers never leave it. Deleted when dropped.
struct Ns(String);

impl Ns {
    fn new(tag: &str) -> Option<Self> {
        if !is_root(tag) {
            return None;
        }
        let name = format!("vo{}-{tag}", std::process::id() % 100_000);
        ip(&["netns", "add", &name]);
        let ns = Ns(name);
        ip(&["-n", &ns.0, "link", "set", "lo", "up", "multicast", "on"]);
        ip(&["-n", &ns.0, "route", "add", "224.0.0.0/4", "dev", "lo"]);
        Some(ns)
    }
}

impl Drop for Ns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "delete", &self.0]).output();
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for ns in [&self.a, &self.b] {
            let _ = Command::new("ip").args(["netns", "delete", ns]).output();
        }
    }
}

/// A topic camera fed by Cyclone DDS (`tools/ros2/publish.py`): `compressed` None sends each
/// frame's pixels as rgb8 `Image`s, `Some("png")` the PNG files as `CompressedImage`s; one
/// broken message goes in the middle. The trajectory equals `vo-infer`'s on the PNGs, the
/// broken message is one error record, and every spooled file is gone once posed.
fn topic_camera(tag: &str, compressed: Option<&str>, kill: Option<&str>) {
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
    let daemon = in_ns(&ns.0, env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["run", "--camera", source, "--out-dir"])
        .arg(&outs)
        .arg("--model")
        .arg(&m)
        .args(["--exit-after-idle", "6"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut p = in_ns(&ns.0, &py);
    p.arg(vo_testkit::root().join("tools/ros2/publish.py"))
        .args([
            "--topic",
            if compressed.is_some() {
                "/cam/image"
            } else {
                "/cam/image_raw"
            },
        ])
        .args(["--width", "128", "--height", "64", "--bad", "5", "--domain"])
        .arg(domain.to_string())
        .arg("--files")
        .args(&files);
    if let Some(c) = compressed {
        p.args(["--compressed", c]);
    }
    let publisher = p.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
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
    let out = outs.join("front.txt");
    common::assert_same_text(&out, &reference);
    let errors = common::errors(&out);
    assert_eq!(errors.len(), 1, "{errors:?}");
    let want = if compressed.is_some() { "tiff" } else { "truncated" };
    assert!(errors[0].1.contains(want), "{errors:?}");
    let left: Vec<_> = std::fs::read_dir(outs.join("front.spool"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert!(left.is_empty(), "spooled files left: {left:?}");
}

#[test]
fn rgb8_images_from_a_topic_are_posed_as_vo_infer_poses_their_pngs() {
    topic_camera("raw_topic", None, None);
}

#[test]
fn kill_9_of_the_cnn_and_of_the_lstm_while_a_topic_streams_lose_nothing() {
    topic_camera("topic_cnn_crash", None, Some("cnn"));
    topic_camera("topic_lstm_crash", Some("png"), Some("lstm"));
}

#[test]
fn png_compressed_images_from_a_topic_are_posed_the_same() {
    topic_camera("compressed_topic", Some("png"), None);
}

#[derive(serde::Deserialize, Debug)]
struct Recorded {
    topic: String,
    stamp_ns: u64,
    frame_id: String,
    child_frame_id: String,
    t: [f64; 3],
    q: [f64; 4],
}

/// The messages of a recording as `mcap` + `mcap-ros2-support` decode them, and whether
/// the file was complete.
fn read_mcap(py: &Path, file: &Path) -> (Vec<Recorded>, bool) {
    let o = Command::new(py)
        .arg(vo_testkit::root().join("tools/ros2/read_mcap.py"))
        .arg(file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let mut msgs = Vec::new();
    let mut complete = false;
    for l in text.lines() {
        if l == "complete" {
            complete = true;
        } else if !l.starts_with("cut after") {
            msgs.push(serde_json::from_str(l).unwrap());
        }
    }
    (msgs, complete)
}

/// `--mcap`: a clean run's recording decodes completely and equals the trajectory; a run
/// cut by kill -9 leaves a file that opens up to its last pose, and the restart records into
/// `FILE.1.mcap` without repeating a stamp.
#[test]
fn mcap_recordings_decode_equal_the_trajectory_and_survive_kill_9() {
    let Some(py) = vo_testkit::python_with("ros2::mcap", "mcap, mcap_ros2") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 55);
    let n = 60;
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(128, 64, n, 56), &cam);
    let out = d.path().join("traj.txt");
    let rec = d.path().join("run.mcap");
    let mut child = common::daemon(&cam, &m, &out, 1.0, &["--mcap", rec.to_str().unwrap()])
        .spawn()
        .unwrap();
    let start = Instant::now();
    while common::lines(&out) < 10 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    let kids = common::children_of(child.id());
    // SAFETY: kill(2) on the daemon we started and its stages.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    for k in kids {
        unsafe { libc::kill(k as i32, libc::SIGKILL) };
    }
    let _ = child.wait();
    let (cut, complete) = read_mcap(&py, &rec);
    assert!(
        !complete && cut.len() >= 2,
        "a cut recording opens: {} messages",
        cut.len()
    );
    let o = common::daemon(&cam, &m, &out, 1.0, &["--mcap", rec.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (rest, complete) = read_mcap(&py, &d.path().join("run.1.mcap"));
    assert!(complete, "a clean exit writes the summary");
    let rows = vo_io::poses::read_kitti(&out).unwrap().poses;
    assert_eq!(rows.len(), n);
    let stamps: Vec<u64> = (0..n).map(|k| mtime_ns(&cam.join(frame_name(k)))).collect();
    // Files written within one clock tick share an mtime: a message is matched to its frame
    // by stamp and pose together, and each frame's message appears once per topic.
    let mut seen = std::collections::HashSet::new();
    for r in cut.iter().chain(&rest) {
        let k = (0..n)
            .find(|&k| stamps[k] == r.stamp_ns && is_pose(r.t, r.q, &rows[k]))
            .unwrap_or_else(|| panic!("{r:?} is no frame's pose at its stamp"));
        assert!(
            seen.insert((r.topic.clone(), k)),
            "{} of frame {k} recorded twice",
            r.topic
        );
        assert_eq!((r.frame_id.as_str(), r.child_frame_id.as_str()), ("odom", "camera"));
        assert!(r.topic == "/vo/odom" || r.topic == "/tf", "{}", r.topic);
    }
    // The restart recorded every pose it wrote: all frames after the cut are in run.1.mcap.
    let odom_after: usize = rest.iter().filter(|r| r.topic == "/vo/odom").count();
    let odom_cut: usize = cut.iter().filter(|r| r.topic == "/vo/odom").count();
    assert!(
        odom_cut + odom_after >= n - 1 && odom_cut + odom_after <= n,
        "{odom_cut} + {odom_after} of {n}"
    );
}

/// Two topic cameras (rgb8 `Image` and jpeg `CompressedImage`) beside a folder camera, one
/// set of stages: each trajectory is `vo-infer`'s on that camera's own files.
#[test]
fn two_topic_cameras_beside_a_folder_camera() {
    let Some(py) = vo_testkit::python_with("ros2::three_cameras", "cyclonedds") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 57);
    let n = 15;
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    common::write_frames(&common::drive(128, 64, n, 58), &a);
    common::write_frames(&common::drive(128, 64, n, 59), &c);
    // Camera b: jpeg files (what its publisher sends as they are).
    std::fs::create_dir_all(&b).unwrap();
    let seq_b = d.path().join("b-png");
    common::write_frames(&common::drive(128, 64, n, 60), &seq_b);
    for k in 0..n {
        let name = frame_name(k).replace(".png", ".jpg");
        image::open(seq_b.join(frame_name(k)))
            .unwrap()
            .to_rgb8()
            .save(b.join(name))
            .unwrap();
    }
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
    let daemon = in_ns(&ns.0, env!("CARGO_BIN_EXE_vo-daemon"))
        .args([
            "run",
            "--camera",
            "a=ros2:/cam/a",
            "--camera",
            "b=ros2-compressed:/cam/b",
            "--camera",
        ])
        .arg(format!("c={}", cam_c.display()))
        .arg("--out-dir")
        .arg(&outs)
        .arg("--model")
        .arg(&m)
        .args(["--exit-after-idle", "6"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let publish = |topic: &str, files: &[std::path::PathBuf], compressed: bool| {
        let mut p = in_ns(&ns.0, &py);
        p.arg(vo_testkit::root().join("tools/ros2/publish.py"))
            .args(["--topic", topic, "--width", "128", "--height", "64", "--domain"])
            .arg(domain.to_string())
            .arg("--files")
            .args(files)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if compressed {
            p.args(["--compressed", "jpeg"]);
        }
        p.spawn().unwrap()
    };
    let (pa, pb) = (publish("/cam/a", &raw, false), publish("/cam/b", &jpgs, true));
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
fn kill_9_of_the_daemon_with_a_topic_camera_duplicates_nothing() {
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
    let daemon = || {
        in_ns(&ns.0, env!("CARGO_BIN_EXE_vo-daemon"))
            .args(["run", "--camera", "front=ros2:/cam/k", "--out-dir"])
            .arg(&outs)
            .arg("--model")
            .arg(&m)
            .args(["--exit-after-idle", "5"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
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
