//! MCAP recordings read back by the mcap Python library.

use super::*;

#[derive(serde::Deserialize, Debug)]
pub(crate) struct Recorded {
    pub(crate) topic: String,
    pub(crate) stamp_ns: u64,
    pub(crate) frame_id: String,
    pub(crate) child_frame_id: String,
    pub(crate) t: [f64; 3],
    pub(crate) q: [f64; 4],
}

/// The messages of a recording as `mcap` + `mcap-ros2-support` decode them, and whether
/// the file was complete.
pub(crate) fn read_mcap(py: &Path, file: &Path) -> (Vec<Recorded>, bool) {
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
pub(crate) fn mcap_recordings_decode_equal_the_trajectory_and_survive_kill_9() {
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
