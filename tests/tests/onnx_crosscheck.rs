//! The engine against an independent runtime: the same model.safetensors built as an ONNX graph
//! (tools/crosscheck/deepvo_onnx.py, ONNX's i, o, f, c gate order) and run by onnxruntime.
//! Conv6 features and 6-vectors over several steps (LSTM state carried) must agree to 1e-4,
//! for both presets. Small config in CI; `VO_CROSSCHECK_FULL=1` adds 608 x 184, hidden 1000.

use std::process::Command;
use vo_engine::{CnnImpl, DeepVo};
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::rng::SplitMix64;
use vo_io::tensors::StoreAs;
use vo_tests::{python_with, root};

fn read_f32(p: &std::path::Path) -> Vec<f32> {
    std::fs::read(p)
        .unwrap()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// max |a - b| / max |b|.
fn rel_diff(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).abs())
        .fold(0.0, f64::max);
    let den = b.iter().map(|y| (*y as f64).abs()).fold(0.0, f64::max).max(1e-30);
    num / den
}

fn check(preset: Preset, height: usize, width: usize, hidden: usize, steps: usize) {
    check_with(ModelConfig::new(preset, height, width, hidden), steps)
}

fn check_with(cfg: vo_io::model::ModelConfig, steps: usize) {
    let d = tempfile::tempdir().unwrap();
    let tensors = DeepVo::init_tensors(&cfg, 42, true);
    let mdir = d.path().join("model");
    ModelDir::write(&mdir, &cfg, &tensors, StoreAs::F32).unwrap();
    check_dir(&mdir, steps);
}

fn check_dir(mdir: &std::path::Path, steps: usize) {
    let Some(py) = python_with("onnx_crosscheck", "onnxruntime, onnx, safetensors, numpy") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let mdir = mdir.to_path_buf();
    let model = DeepVo::load(&mdir).unwrap();
    let c = &model.config;
    let (preset, height, width) = (c.preset, c.height, c.width);
    let mut rng = SplitMix64::new(7);
    let n = model.encoder.input_len();
    let pairs: Vec<f32> = (0..steps * n).map(|_| rng.range(-1.5, 1.5) as f32).collect();
    let pairs_path = d.path().join("pairs.f32");
    std::fs::write(
        &pairs_path,
        pairs.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
    )
    .unwrap();
    let (fo, po) = (d.path().join("feat.f32"), d.path().join("pose.f32"));
    let out = Command::new(&py)
        .arg(root().join("tools/crosscheck/deepvo_onnx.py"))
        .args([
            "run",
            mdir.to_str().unwrap(),
            pairs_path.to_str().unwrap(),
            &steps.to_string(),
        ])
        .args([fo.to_str().unwrap(), po.to_str().unwrap(), "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "onnxruntime side failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (ort_feat, ort_pose) = (read_f32(&fo), read_f32(&po));
    let f = model.encoder.feature_len();
    every_impl_against_ort(&model, &pairs, (&ort_feat, &ort_pose), steps);
    // Where the fast encoder's error comes from: each layer's output against the reference's
    // (which equals onnxruntime's to ≈ 1e-6), on the first pair.
    let pair = vo_engine::Pair::stacked(&pairs[..n]);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut out = vec![0.0; f];
    model
        .encoder
        .forward_each(pair, &mut out, &mut model.encoder.scratch(), 2, |_, _, o| {
            a.push(o.to_vec())
        })
        .unwrap();
    vo_cnn::FastEncoder::new(&model.encoder)
        .encode_each(pair, &mut out, 2, |_, _, o| b.push(o.to_vec()))
        .unwrap();
    let per: Vec<String> = vo_cnn::TABLE_I
        .iter()
        .zip(a.iter().zip(&b))
        .map(|(l, (r, fa))| format!("{} {:.1e}", l.name, rel_diff(fa, r)))
        .collect();
    println!(
        "{preset:?} {width}x{height}: fast vs reference per layer: {}",
        per.join(", ")
    );
}

#[test]
fn paper_preset_small() {
    check(Preset::Paper, 64, 128, 32, 4);
}

#[test]
fn deepvo_pytorch_preset_small() {
    check(Preset::DeepVoPytorch, 64, 128, 32, 4);
}

/// A narrower model (the bundled demo model's shape): channels come from the weights.
#[test]
fn narrow_channels() {
    let mut cfg = ModelConfig::new(Preset::Paper, 64, 192, 16);
    cfg.channels = Some(vo_cnn::TABLE_I_CHANNELS.map(|c| c / 4));
    check_with(cfg, 3);
}

/// The trained model the repository ships (real weights, not an initialisation).
#[test]
fn bundled_demo_model() {
    check_dir(&root().join("models/deepvo-synth"), 4);
}

#[test]
fn full_size_when_asked() {
    if !vo_tests::opt_in(
        "onnx_crosscheck::full_size_when_asked",
        "VO_CROSSCHECK_FULL",
        "the 608 x 184 and 1280 x 384, hidden 1000 cross-check",
    ) {
        return;
    }
    check(Preset::Paper, 184, 608, 1000, 3);
    check(Preset::DeepVoPytorch, 184, 608, 1000, 3);
    check(Preset::Paper, 384, 1280, 1000, 2);
    check(Preset::DeepVoPytorch, 384, 1280, 1000, 2);
}

/// Each CNN implementation (the LSTM in f32) against onnxruntime's features and poses.
fn every_impl_against_ort(model: &DeepVo, pairs: &[f32], (ort_feat, ort_pose): (&[f32], &[f32]), steps: usize) {
    let c = &model.config;
    let (preset, height, width, hidden) = (c.preset, c.height, c.width, c.hidden);
    let (n, f) = (model.encoder.input_len(), model.encoder.feature_len());
    for imp in CnnImpl::ALL {
        if let Some(feature) = imp.missing() {
            vo_testkit::cpu_lacks(&format!("onnx_crosscheck::{imp}"), feature);
            continue;
        }
        let mut cnn = imp.build(model.encoder.clone()).unwrap();
        let mut feat = vec![0.0; f];
        let mut state = model.lstm.zero_state();
        let (mut worst_f, mut worst_p) = (0.0f64, 0.0f64);
        for t in 0..steps {
            cnn.encode(vo_engine::Pair::stacked(&pairs[t * n..(t + 1) * n]), &mut feat, 2)
                .unwrap();
            let df = rel_diff(&feat, &ort_feat[t * f..(t + 1) * f]);
            let pose = model.lstm.step(&feat, &mut state, 2).unwrap();
            let dp = rel_diff(&pose, &ort_pose[t * 6..(t + 1) * 6]);
            println!(
                "{preset:?} {width}x{height} hidden {hidden} cnn {imp} step {t}: features {df:.2e}, pose {dp:.2e} (max|a-b|/max|b|); pose {pose:?}"
            );
            worst_f = worst_f.max(df);
            worst_p = worst_p.max(dp);
        }
        // bf16 keeps 8 bits of each weight and input: measured (Zen 4) features within 1.1e-2
        // at every size, poses within 4.9e-2 at 1280 x 384 hidden 1000 (random weights, which
        // a 1000-unit LSTM amplifies); the bars are about twice that.
        let (bar_f, bar_p) = if imp.is_bf16() { (3e-2, 1e-1) } else { (1e-4, 1e-4) };
        assert!(worst_f <= bar_f, "{imp}: features differ by {worst_f:e}");
        assert!(worst_p <= bar_p, "{imp}: poses differ by {worst_p:e}");
    }
}
