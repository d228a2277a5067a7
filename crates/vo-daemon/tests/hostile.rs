//! A hostile camera directory: links out of it, names that are not UTF-8, a decompression bomb,
//! a burst of 1000 files. Each bad entry gives one clear error record; the stream goes on.

mod common;

use common::{daemon, events, finish, model, vo_infer};

use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::time::Duration;
use vo_synth::{Drive, SynthConfig, frame_name};

fn run_daemon(cam: &Path, m: &Path, out: &Path) -> std::process::Output {
    finish(daemon(cam, m, out, 2.0, &[]).spawn().unwrap(), Duration::from_secs(240))
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for b in data {
        c ^= *b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// A PNG whose header claims `w x h` grey pixels, followed by a few bytes of data.
fn bomb_png(w: u32, h: u32) -> Vec<u8> {
    let mut v = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut chunk = |kind: &[u8], data: &[u8]| {
        v.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        v.extend_from_slice(&body);
        v.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9C, 0x63, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01]);
    chunk(b"IEND", &[]);
    v
}

#[test]
fn links_out_bad_names_and_a_bomb_are_refused_and_reported() {
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path(), 64, 128, 16, 3);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let dr = Drive::generate(SynthConfig {
        width: 192,
        height: 64,
        frames: 10,
        seed: 31,
    })
    .unwrap();
    let mut buf = Vec::new();
    for k in 0..10 {
        dr.write_png(k, &cam.join(frame_name(k)), &mut buf).unwrap();
    }
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &cam, &reference);
    let secret = d.path().join("outside.png");
    std::fs::copy(cam.join(frame_name(3)), &secret).unwrap();
    std::os::unix::fs::symlink(&secret, cam.join("000004b.png")).unwrap();
    std::fs::write(cam.join("000006b.png"), bomb_png(20000, 20000)).unwrap();
    std::fs::write(cam.join(OsStr::from_bytes(b"00000\xff\xfe.png")), b"x").unwrap();
    let out = d.path().join("traj.txt");
    let o = run_daemon(&cam, &m, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&reference).unwrap()
    );
    let errs = common::errors(&out);
    println!("{errs:#?}");
    assert_eq!(errs.len(), 3, "{errs:?}");
    let find = |name: &str| errs.iter().find(|(f, _)| f.contains(name)).unwrap().1.clone();
    assert!(find("000004b.png").contains("outside the camera directory"));
    assert!(find("000006b.png").contains("exceeds the decode limits"));
    assert!(errs.iter().any(|(_, e)| e.contains("not valid UTF-8")));
}

#[test]
fn a_burst_of_1000_files_is_processed_in_order() {
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path(), 64, 64, 8, 3);
    let cam = d.path().join("cam");
    let src = d.path().join("src");
    std::fs::create_dir_all(&cam).unwrap();
    std::fs::create_dir_all(&src).unwrap();
    let dr = Drive::generate(SynthConfig {
        width: 64,
        height: 64,
        frames: 25,
        seed: 32,
    })
    .unwrap();
    let mut buf = Vec::new();
    for k in 0..25 {
        dr.write_png(k, &src.join(frame_name(k)), &mut buf).unwrap();
    }
    // Names without zero padding: natural order, not byte order, is capture order.
    for k in 0..1000 {
        std::fs::copy(src.join(frame_name(k % 25)), src.join(format!("f{k}.png"))).unwrap();
    }
    let burst = d.path().join("burst");
    std::fs::create_dir_all(&burst).unwrap();
    for k in 0..1000 {
        std::fs::rename(src.join(format!("f{k}.png")), burst.join(format!("f{k}.png"))).unwrap();
    }
    let reference = d.path().join("ref.txt");
    vo_infer(&m, &burst, &reference);
    // All 1000 appear at once in the watched directory.
    std::fs::remove_dir(&cam).unwrap();
    std::fs::rename(&burst, &cam).unwrap();
    let out = d.path().join("traj.txt");
    let o = run_daemon(&cam, &m, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = std::fs::read_to_string(&out).unwrap();
    assert_eq!(got.lines().count(), 1000);
    assert_eq!(got, std::fs::read_to_string(&reference).unwrap());
    let ev = events(&out);
    let names: Vec<String> = ev.iter().map(|e| e.file.clone()).collect();
    let want: Vec<String> = (0..1000).map(|k| format!("f{k}.png")).collect();
    assert_eq!(names, want);
}
