//! `vo-infer` end to end on a synthetic drive: outputs exist, parse, agree with the in-process
//! engine and with each other; bad arguments give clear errors.

use std::process::Command;
use vo_engine::{CnnImpl, DeepVo, Stream};
use vo_io::geometry::{PoseVector, integrate_vectors};
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::poses::read_kitti;
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig};

#[test]
fn runs_a_folder_and_matches_the_library() {
    let d = tempfile::tempdir().unwrap();
    let drive = Drive::generate(SynthConfig {
        width: 192,
        height: 64,
        frames: 12,
        seed: 4,
    })
    .unwrap();
    drive.write_sequence(&d.path().join("seq"), 2, &|| {}).unwrap();
    let cfg = ModelConfig::new(Preset::DeepVoPytorch, 64, 128, 16);
    let mdir = d.path().join("model");
    ModelDir::write(&mdir, &cfg, &DeepVo::init_tensors(&cfg, 5, true), StoreAs::F32).unwrap();
    let (out, rel) = (d.path().join("traj.txt"), d.path().join("rel.txt"));
    let st = Command::new(env!("CARGO_BIN_EXE_vo-infer"))
        .args(["--model", mdir.to_str().unwrap(), "--images"])
        .arg(d.path().join("seq/image_2"))
        .args([
            "--out",
            out.to_str().unwrap(),
            "--relative",
            rel.to_str().unwrap(),
            "--threads",
            "2",
        ])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let traj = read_kitti(&out).unwrap().poses;
    assert_eq!(traj.len(), 12);
    assert_eq!(traj[0], vo_io::Se3::IDENTITY);
    let rel_rows: Vec<[f32; 6]> = std::fs::read_to_string(&rel)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f32> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            v.try_into().unwrap()
        })
        .collect();
    assert_eq!(rel_rows.len(), 11);
    // The trajectory is the integral of the printed 6-vectors.
    let vecs: Vec<PoseVector> = rel_rows.iter().map(PoseVector::from_f32).collect();
    let integ = integrate_vectors(vo_io::Se3::IDENTITY, &vecs);
    for (a, b) in integ.iter().zip(&traj) {
        assert!(a.max_abs_diff(b) < 1e-12);
    }
    // Same numbers as the library's streaming engine.
    let model = DeepVo::load(&mdir).unwrap();
    let mut dec = model.decoder().unwrap();
    let mut stream = Stream::new(
        CnnImpl::default().build(model.encoder).unwrap(),
        Box::new(model.lstm),
        1,
    );
    let mut frame = vec![0.0; model.config.frame_size().unwrap().frame_len()];
    let images = vo_io::dataset::list_images(&d.path().join("seq/image_2")).unwrap();
    for (k, p) in images.iter().enumerate() {
        dec.decode_file(p, &mut frame).unwrap();
        let step = stream.push(&frame).unwrap();
        if k > 0 {
            assert_eq!(step.relative, rel_rows[k - 1], "step {k}");
        }
        assert_eq!(step.pose, traj[k], "pose {k}");
    }
}

#[test]
fn clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_vo-infer"))
            .args(args)
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (code, err) = run(&[
        "--model",
        "/nonexistent/model",
        "--images",
        d.path().to_str().unwrap(),
        "--out",
        "/tmp/x.txt",
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("no PNG or JPEG"), "{err}");
    std::fs::write(d.path().join("0.png"), b"x").unwrap();
    let (_, err) = run(&[
        "--model",
        "/nonexistent/model",
        "--images",
        d.path().to_str().unwrap(),
        "--out",
        "/tmp/x.txt",
    ]);
    assert!(
        err.contains("/nonexistent/model") && err.contains("does not exist"),
        "{err}"
    );
    let (code, out) = {
        let o = Command::new(env!("CARGO_BIN_EXE_vo-infer"))
            .arg("--help")
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned())
    };
    assert_eq!(code, Some(0));
    assert!(out.contains("--relative") && out.contains("rx ry rz tx ty tz"), "{out}");
}
