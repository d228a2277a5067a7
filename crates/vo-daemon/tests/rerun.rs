//! `vo-daemon run --rerun FILE.rrd`, read back with rerun-sdk's own reader
//! (tools/crosscheck/read_rrd.py): one camera pose per pose written, at its frame, equal to
//! the trajectory's row; the path so far; the stage times; thumbnails of the frames. In a
//! build without rerun, the flag is a clear error instead.

mod common;

use common::*;
use std::process::Command;

const TEST: &str = "rerun_view";

type Rows = Vec<serde_json::Value>;

/// What each entity of the recording holds (see read_rrd.py).
fn read_back(py: &std::path::Path, rrd: &std::path::Path) -> serde_json::Map<String, serde_json::Value> {
    let o = Command::new(py)
        .arg(vo_testkit::root().join("tools/crosscheck/read_rrd.py"))
        .arg(rrd)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn rows<'a>(m: &'a serde_json::Map<String, serde_json::Value>, entity: &str) -> &'a Rows {
    m.get(entity)
        .and_then(|v| v.as_array())
        .unwrap_or_else(|| panic!("no {entity} in the recording: {:?}", m.keys().collect::<Vec<_>>()))
}

fn translation(row: &serde_json::Value) -> [f64; 3] {
    let t = &row["Transform3D:translation"][0];
    std::array::from_fn(|i| t[i].as_f64().unwrap())
}

#[test]
fn every_pose_is_in_the_recording_at_its_frame() {
    let d = tempfile::tempdir().unwrap();
    let rrd = d.path().join("run.rrd");
    let model = model(d.path(), 64, 128, 16, 3);
    let cam = d.path().join("cam");
    let dr = drive(128, 64, 12, 5);
    write_frames(&dr, &cam);
    std::fs::write(cam.join(vo_synth::frame_name(12)), b"\x89PNG\r\n\x1a\n not really").unwrap();
    let out = d.path().join("traj.txt");
    let o = daemon(&cam, &model, &out, 1.5, &["--rerun", rrd.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && err.contains("built without rerun") {
        assert!(
            err.contains("--features rerun"),
            "the error says how to get rerun: {err}"
        );
        vo_testkit::skip(
            TEST,
            "vo-daemon was built without rerun (tools/test.sh builds with --features vo-view/rerun)",
        );
        return;
    }
    assert!(o.status.success(), "{err}");
    let Some(py) = vo_testkit::python_with(TEST, "rerun") else {
        return;
    };
    let view = read_back(&py, &rrd);
    let poses: Vec<(u64, [f64; 3])> = events(&out)
        .iter()
        .filter(|e| matches!(e.what, vo_daemon::records::Event::Pose(_)))
        .map(|e| e.frame)
        .zip(std::fs::read_to_string(&out).unwrap().lines().map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[3], v[7], v[11]]
        }))
        .collect();
    assert_eq!(poses.len(), dr.len(), "one pose per frame, none for the corrupt file");
    let camera = rows(&view, "/world/default/camera");
    assert_eq!(camera.len(), poses.len(), "one camera pose per pose written");
    for (row, (frame, t)) in camera.iter().zip(&poses) {
        assert_eq!(row["frame"].as_u64(), Some(*frame));
        assert!(row["capture"].is_number(), "the capture timeline is set: {row}");
        let got = translation(row);
        for i in 0..3 {
            assert!(
                (got[i] - t[i]).abs() <= 1e-5 * (1.0 + t[i].abs()),
                "frame {frame}: {got:?} vs {t:?}"
            );
        }
    }
    // The path so far: the last strip ends at the last pose and holds every one before it.
    let strips = rows(&view, "/world/default/trajectory/0");
    assert_eq!(strips.len(), poses.len());
    let last = &strips.last().unwrap()["LineStrips3D:strips"][0];
    assert_eq!(last.as_array().unwrap().len(), poses.len());
    for name in ["decode", "cnn", "lstm", "latency"] {
        let s = rows(&view, &format!("/timings/default/{name}"));
        assert_eq!(s.len(), poses.len(), "{name}");
        assert!(s.iter().all(|r| r["Scalars:scalars"][0].as_f64().unwrap() >= 0.0));
    }
    // Thumbnails are skipped while one is being made, never late: some, each a whole frame.
    let frames = rows(&view, "/frames/default");
    assert!(!frames.is_empty() && frames.len() <= poses.len());
    assert!(
        frames.iter().all(|r| r["Image:buffer"][0] == 128 * 64 * 3),
        "{:?}",
        frames[0]
    );
    assert!(rows(&view, "/world").iter().all(|r| r["static"] == true));
    // A viewer that is not there: the daemon still writes every pose.
    let out2 = d.path().join("traj2.txt");
    let o = daemon(&cam, &model, &out2, 1.5, &["--rerun-connect", "127.0.0.1:9"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&out2).unwrap(), std::fs::read(&out).unwrap());
}
