//! `vo-synth` end to end: a real process writes a sequence directory the data layer reads back.

use std::process::Command;
use vo_io::dataset::SequenceDir;
use vo_io::frame::{FrameDecoder, FrameSize, Normalization};

#[test]
fn writes_50_decodable_frames_with_poses_and_times() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("drive");
    let status = Command::new(env!("CARGO_BIN_EXE_vo-synth"))
        .args([
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "50",
            "--seed",
            "11",
            "--quiet",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let seq = SequenceDir::open(&out, None).unwrap();
    assert_eq!(seq.len(), 50);
    assert_eq!(seq.poses.as_ref().unwrap().len(), 50);
    let times = seq.times.as_ref().unwrap();
    assert_eq!(times.len(), 50);
    assert!((times[49] - 4.9).abs() < 1e-12);
    assert_eq!(seq.calib.as_ref().unwrap().matrices.len(), 2);
    let size = FrameSize::new(640, 192).unwrap();
    let mut dec = FrameDecoder::new(size, Normalization::UNIT);
    let mut buf = vec![0.0; size.frame_len()];
    for img in &seq.images {
        let info = dec.decode_file(img, &mut buf).unwrap();
        assert_eq!((info.width, info.height, info.channels), (640, 192, 3));
    }
    // Moving forward: the last pose is metres ahead of the first along +z.
    assert!(seq.poses.as_ref().unwrap()[49].t[2] > 10.0);
}

#[test]
fn help_and_bad_arguments() {
    let help = Command::new(env!("CARGO_BIN_EXE_vo-synth"))
        .arg("--help")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.status.success() && text.contains("--frames") && text.contains("--seed"),
        "{text}"
    );
    let bad = Command::new(env!("CARGO_BIN_EXE_vo-synth"))
        .args(["--out", "/tmp/x", "--frames", "0"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("at least one frame"));
}
