//! MCAP recordings read back by the mcap Python library.

use super::*;

#[derive(serde::Deserialize, Debug)]
pub(crate) struct Recorded {
    pub(crate) topic: String,
    pub(crate) stamp_ns: u64,
    pub(crate) frame_id: String,
    #[serde(default)]
    pub(crate) child_frame_id: String,
    #[serde(default)]
    pub(crate) t: [f64; 3],
    #[serde(default)]
    pub(crate) q: [f64; 4],
    /// A CompressedImage's format, size and 4 x 4 grey cell means (Pillow's decode).
    pub(crate) format: Option<String>,
    pub(crate) size: Option<[u32; 2]>,
    pub(crate) cells: Option<Vec<f64>>,
}

/// The 4 x 4 grey cell means of an image file, as read_mcap.py takes them (ITU-R 601 luma).
fn cells(path: &Path) -> Vec<f64> {
    let img = image::open(path).unwrap().to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut out = Vec::new();
    for cy in 0..4 {
        for cx in 0..4 {
            let (xs, ys) = (cx * w / 4..(cx + 1) * w / 4, cy * h / 4..(cy + 1) * h / 4);
            let n = (xs.len() * ys.len()) as f64;
            let sum: f64 = ys
                .flat_map(|y| xs.clone().map(move |x| (x, y)))
                .map(|(x, y)| {
                    let p = img.get_pixel(x as u32, y as u32).0;
                    0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
                })
                .sum();
            out.push(sum / n);
        }
    }
    out
}

/// Each recorded frame is its pose's frame, shrunk to 320 px wide, stamped as the pose.
fn check_images(images: &[&Recorded], cam: &Path, stamps: &[u64]) {
    for r in images {
        assert_eq!(
            (r.topic.as_str(), r.frame_id.as_str()),
            ("/vo/image/compressed", "camera")
        );
        assert_eq!((r.format.as_deref(), r.size), (Some("jpeg"), Some([320, 160])), "{r:?}");
        let got = r.cells.as_ref().unwrap();
        let near = |k: usize| {
            cells(&cam.join(frame_name(k)))
                .iter()
                .zip(got)
                .all(|(a, b)| (a - b).abs() < 6.0)
        };
        assert!(
            (0..stamps.len()).any(|k| stamps[k] == r.stamp_ns && near(k)),
            "the image at {} is no frame of that stamp",
            r.stamp_ns
        );
    }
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
/// `FILE.1.mcap` without repeating a stamp. With `--mcap-images` each pose's frame is there
/// too, shrunk (400 x 200 → 320 x 160), decoded by Pillow to that frame's picture.
#[test]
pub(crate) fn mcap_recordings_decode_equal_the_trajectory_and_survive_kill_9() {
    let Some(py) = vo_testkit::python_with("ros2::mcap", "mcap, mcap_ros2") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 55);
    let n = 60;
    let cam = d.path().join("cam");
    common::write_frames(&common::drive(400, 200, n, 56), &cam);
    let out = d.path().join("traj.txt");
    let rec = d.path().join("run.mcap");
    let mut child = common::daemon(&cam, &m, &out, 1.0, &["--mcap", rec.to_str().unwrap(), "--mcap-images"])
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
    let o = common::daemon(&cam, &m, &out, 1.0, &["--mcap", rec.to_str().unwrap(), "--mcap-images"])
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
    let (images, poses): (Vec<&Recorded>, Vec<&Recorded>) = cut.iter().chain(&rest).partition(|r| r.format.is_some());
    check_images(&images, &cam, &stamps);
    let n_odom = poses.iter().filter(|r| r.topic == "/vo/odom").count();
    assert_eq!(images.len(), n_odom, "one image per pose");
    let mut seen = std::collections::HashSet::new();
    for r in poses {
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
