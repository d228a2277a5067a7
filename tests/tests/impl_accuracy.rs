//! What choosing a faster implementation does to the trajectory: the bundled model on the
//! demo's unseen drive (seed 2026, 600 frames) and on the KITTI 06 clip, with each CNN
//! implementation (and each LSTM implementation), against `reference` + `f32`: the largest
//! difference of the network's 6-vectors and of the poses, and the KITTI t_rel of each.

use std::path::Path;
use vo_engine::offline::{Inferred, infer_folder};
use vo_engine::{CnnImpl, LstmImpl};
use vo_io::Se3;
use vo_tests::{root, shared_data};

fn bundled() -> std::path::PathBuf {
    root().join("models/deepvo-synth")
}

/// max |Δ| over the 6-vectors and over the pose translations (m).
fn diffs(a: &Inferred, b: &Inferred) -> (f64, f64) {
    let v = a
        .relative
        .iter()
        .zip(&b.relative)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs() as f64))
        .fold(0.0, f64::max);
    let t = a
        .poses
        .iter()
        .zip(&b.poses)
        .map(|(p, q): (&Se3, &Se3)| (0..3).map(|i| (p.t[i] - q.t[i]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    (v, t)
}

fn t_rel(gt: &[Se3], est: &[Se3]) -> Option<f64> {
    vo_eval::kitti::evaluate(gt, est, Path::new("gt"))
        .ok()
        .map(|r| r.t_rel_pct)
}

/// Every implementation pair against the reference on `images`; returns the largest 6-vector
/// difference of each.
fn compare(what: &str, images: &Path, gt: &[Se3]) -> Vec<(String, f64)> {
    let base = infer_folder(&bundled(), images, 2, CnnImpl::Reference, LstmImpl::F32).unwrap();
    let tb = t_rel(gt, &base.poses);
    let mut out = Vec::new();
    for cnn in CnnImpl::ALL {
        if let Some(feature) = cnn.missing() {
            vo_testkit::cpu_lacks(&format!("impl_accuracy::{cnn}"), feature);
            continue;
        }
        for lstm in LstmImpl::ALL {
            if (*cnn, *lstm) == (CnnImpl::Reference, LstmImpl::F32) {
                continue;
            }
            let r = infer_folder(&bundled(), images, 2, *cnn, *lstm).unwrap();
            let (dv, dt) = diffs(&r, &base);
            let t = t_rel(gt, &r.poses);
            println!(
                "{what}: cnn {cnn} + lstm {lstm} vs reference + f32: max |Δ 6-vector| {dv:.2e}, max |Δ position| {dt:.2e} m; t_rel {} vs {}",
                t.map_or("n/a".into(), |v| format!("{v:.4} %")),
                tb.map_or("n/a".into(), |v| format!("{v:.4} %"))
            );
            if let (Some(a), Some(b)) = (t, tb) {
                // bf16 may move t_rel by half a point (the bar); f32 kernels by 0.05.
                let points = if cnn.is_bf16() { 0.5 } else { 0.05 };
                assert!((a - b).abs() < points, "{what} {cnn}+{lstm}: t_rel {a} vs {b}");
            }
            out.push((format!("{cnn}+{lstm}"), dv));
        }
    }
    out
}

/// f32 LSTMs differ only by the CNN's rounding; f16 weights keep 11 bits, so 10x more.
fn bar(name: &str) -> f64 {
    match name {
        n if n.starts_with("bf16") => 5e-2,
        n if n.ends_with("+f32") => 1e-4,
        _ => 1e-3,
    }
}

#[test]
fn the_demo_drive_with_each_implementation() {
    let d = tempfile::tempdir().unwrap();
    let cfg = vo_io::model::ModelDir::read_config(&bundled()).unwrap();
    let drive = vo_synth::Drive::generate(vo_synth::SynthConfig {
        width: 2 * cfg.width as u32,
        height: 2 * cfg.height as u32,
        frames: 600,
        seed: 2026,
    })
    .unwrap();
    drive.write_sequence(&d.path().join("seq"), 2, &|| {}).unwrap();
    for (name, dv) in compare("demo drive (seed 2026)", &d.path().join("seq/image_2"), &drive.poses) {
        assert!(dv < bar(&name), "{name}: {dv}");
    }
}

#[test]
fn the_kitti06_clip_with_each_implementation() {
    let Some(data) = shared_data("impl_accuracy::kitti06") else {
        return;
    };
    let clip = data.join("kitti06-clip");
    let gt = vo_io::poses::read_kitti(&clip.join("poses.txt")).unwrap().poses;
    for (name, dv) in compare("KITTI 06 clip", &clip.join("image_l"), &gt) {
        assert!(dv < bar(&name), "{name}: {dv}");
    }
}
