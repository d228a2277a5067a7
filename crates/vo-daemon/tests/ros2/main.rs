//! The daemon on a ROS 2 network, against an independent peer: Eclipse Cyclone DDS from
//! Python (`tools/ros2/listen.py`, the DDS ROS 2 ships as rmw_cyclonedds) subscribes to our
//! `nav_msgs/msg/Odometry` and `/tf` with ROS 2's naming. Every pose received equals
//! `vo-infer`'s on the same frames (in ROS axes, ≤ 1e-6 through the quaternion), stamps are
//! the frames' capture times, counts and frame ids as configured. Once on one host, once with
//! the daemon and the listener in two network namespaces joined by a veth pair. Every DDS
//! participant of these tests runs in a network namespace the test made (loopback only, or
//! the veth pair), so no discovery traffic leaves links they made; they need root, as CI has.
#![cfg(feature = "ros2")]

#[path = "../common/mod.rs"]
mod common;
mod netns;
mod recording;
mod topics;
use netns::*;

use std::io::BufRead;
use std::path::{Path, PathBuf};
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
