//! Bad files on disk: each gives a typed error that names the file (and the line).

use std::path::Path;
use vo_io::Error;
use vo_io::frame::{FrameDecoder, FrameSize, Normalization};
use vo_io::poses::{read_kitti, read_tum};

fn png(dir: &Path) -> Vec<u8> {
    let img = image::RgbImage::from_fn(128, 64, |x, y| image::Rgb([x as u8, y as u8, 7]));
    let p = dir.join("good.png");
    img.save(&p).unwrap();
    std::fs::read(p).unwrap()
}

fn decode(path: &Path) -> Result<(), Error> {
    let size = FrameSize::new(64, 64).unwrap();
    let mut out = vec![0.0; size.frame_len()];
    FrameDecoder::new(size, Normalization::UNIT)
        .decode_file(path, &mut out)
        .map(|_| ())
}

#[test]
fn broken_images() {
    let d = tempfile::tempdir().unwrap();
    let good = png(d.path());
    let cases = [
        ("truncated.png", good[..good.len() * 2 / 3].to_vec()),
        ("zero.png", Vec::new()),
        ("text.png", b"this is not an image\n".to_vec()),
    ];
    for (name, bytes) in cases {
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = decode(&p).unwrap_err();
        let msg = e.to_string();
        println!("{name}: {msg}");
        assert!(msg.contains(&p.display().to_string()), "{msg}");
        match name {
            "zero.png" => assert!(matches!(e, Error::Empty { .. })),
            _ => assert!(matches!(e, Error::Decode { .. })),
        }
    }
    let e = decode(&d.path().join("missing.png")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }) && e.to_string().contains("missing.png"));
    assert!(decode(&d.path().join("good.png")).is_ok());
}

#[test]
fn broken_pose_files() {
    let d = tempfile::tempdir().unwrap();
    let row = "1 0 0 0 0 1 0 0 0 0 1 0";
    let cases = [
        ("eleven.txt", format!("{row}\n1 0 0 0 0 1 0 0 0 0 1\n"), 2, "found 11"),
        (
            "nan.txt",
            format!("{row}\n{row}\n1 0 0 NaN 0 1 0 0 0 0 1 0\n"),
            3,
            "not finite",
        ),
        ("word.txt", "1 0 0 x 0 1 0 0 0 0 1 0\n".to_string(), 1, "not a number"),
    ];
    for (name, text, line, what) in cases {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        let e = read_kitti(&p).unwrap_err();
        let msg = e.to_string();
        println!("{msg}");
        assert!(matches!(e, Error::Parse { line: l, .. } if l == line), "{msg}");
        assert!(
            msg.contains(&format!("{}:{line}:", p.display())) && msg.contains(what),
            "{msg}"
        );
    }
    let p = d.path().join("bad.tum");
    std::fs::write(&p, "# header\n0.0 1 2 3 0 0 0 1\n0.1 1 2 3 0 0 nan 1\n").unwrap();
    let msg = read_tum(&p).unwrap_err().to_string();
    assert!(msg.contains("bad.tum:3:"), "{msg}");
}

#[test]
fn width_not_a_multiple_of_64() {
    let e = FrameSize::new(600, 192).unwrap_err();
    assert!(matches!(e, Error::FrameSize { width: 600, .. }));
    assert!(e.to_string().contains("multiples of 64"), "{e}");
}
