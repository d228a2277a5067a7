//! Broken model directories: each gives an error that names the tensor (or the file), never a
//! panic; f16 and bf16 weights load as f32.

use std::path::Path;
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::tensors::{StoreAs, Tensor, TensorMap};

fn write(dir: &Path, t: &TensorMap, preset: Preset) {
    ModelDir::write(dir, &ModelConfig::new(preset, 64, 64, 8), t, StoreAs::F32).unwrap();
}

fn fresh(preset: Preset) -> TensorMap {
    DeepVo::init_tensors(&ModelConfig::new(preset, 64, 64, 8), 1, false)
}

fn load_err(dir: &Path) -> String {
    let e = DeepVo::load(dir).err().expect("must fail");
    format!("{e:#}")
}

#[test]
fn tensor_level_errors_name_the_tensor() {
    let d = tempfile::tempdir().unwrap();
    let mut cases: Vec<(&str, TensorMap, &str)> = Vec::new();
    let mut missing = fresh(Preset::Paper);
    missing = {
        let mut m = TensorMap::new("x");
        for n in missing.names().filter(|n| *n != "conv4_1.0.bias") {
            m.insert(n, missing.get(n).unwrap().clone());
        }
        m
    };
    cases.push(("missing", missing, "tensor \"conv4_1.0.bias\": missing"));
    let mut extra = fresh(Preset::Paper);
    extra.insert("decoder.weight", Tensor::new(vec![2], vec![0.0; 2]));
    cases.push(("unexpected", extra, "tensor \"decoder.weight\": unexpected"));
    let mut shape = fresh(Preset::Paper);
    shape.insert("rnn.weight_hh_l1", Tensor::new(vec![32, 7], vec![0.0; 224]));
    cases.push((
        "shape",
        shape,
        "tensor \"rnn.weight_hh_l1\": wrong shape: expected [32, 8], found [32, 7]",
    ));
    let mut nan = fresh(Preset::DeepVoPytorch);
    let mut v = nan.get("conv2.1.running_var").unwrap().clone();
    v.data[3] = f32::INFINITY;
    nan.insert("conv2.1.running_var", v);
    cases.push((
        "nonfinite",
        nan,
        "tensor \"conv2.1.running_var\": non-finite value inf at flat index 3",
    ));
    let wrong_preset = fresh(Preset::Paper);
    cases.push(("preset", wrong_preset, "tensor \"conv1.1.weight\": missing"));
    for (name, t, want) in cases {
        let dir = d.path().join(name);
        let preset = if name == "nonfinite" || name == "preset" {
            Preset::DeepVoPytorch
        } else {
            Preset::Paper
        };
        write(&dir, &t, preset);
        let e = load_err(&dir);
        println!("{name}: {e}");
        assert!(e.contains(want), "{name}: wanted {want:?} in {e:?}");
        assert!(e.contains("model.safetensors"), "{e}");
    }
}

#[test]
fn file_level_errors() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("m");
    write(&dir, &fresh(Preset::Paper), Preset::Paper);
    let st = dir.join("model.safetensors");
    let bytes = std::fs::read(&st).unwrap();
    // Header length pointing past the end of the file.
    let mut big = bytes.clone();
    big[..8].copy_from_slice(&(bytes.len() as u64).to_le_bytes());
    std::fs::write(&st, &big).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("larger than the file") && e.contains("model.safetensors"),
        "{e}"
    );
    // Truncated data.
    std::fs::write(&st, &bytes[..bytes.len() - 100]).unwrap();
    let e = load_err(&dir);
    assert!(e.contains("model.safetensors") && e.contains("tensor"), "{e}");
    // Wrong dtype.
    let hdr = br#"{"conv1.0.weight":{"dtype":"I32","shape":[1],"data_offsets":[0,4]}}"#;
    let mut f = (hdr.len() as u64).to_le_bytes().to_vec();
    f.extend_from_slice(hdr);
    f.extend_from_slice(&[0; 4]);
    std::fs::write(&st, &f).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("\"conv1.0.weight\"") && e.contains("dtype I32 is not supported"),
        "{e}"
    );
    // Config problems name config.json.
    std::fs::write(&st, &bytes).unwrap();
    std::fs::write(dir.join("config.json"), r#"{"preset": "resnet", "height": 64}"#).unwrap();
    let e = load_err(&dir);
    assert!(e.contains("config.json") && e.contains("resnet"), "{e}");
    let e = load_err(&d.path().join("nowhere"));
    assert!(e.contains("nowhere") && e.contains("does not exist"), "{e}");
}

#[test]
fn half_precision_weights_load() {
    let d = tempfile::tempdir().unwrap();
    let t = fresh(Preset::DeepVoPytorch);
    let cfg = ModelConfig::new(Preset::DeepVoPytorch, 64, 64, 8);
    ModelDir::write(&d.path().join("f16"), &cfg, &t, StoreAs::F16).unwrap();
    let m = DeepVo::load(&d.path().join("f16")).unwrap();
    let orig = &t.get("rnn.weight_ih_l0").unwrap().data;
    let worst = m.lstm.layers[0]
        .w_ih
        .iter()
        .zip(orig)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst < 1e-3, "{worst}");
    // bf16: hand-built file with one tensor.
    let bf: Vec<u8> = [1.5f32, -2.0]
        .iter()
        .flat_map(|v| half::bf16::from_f32(*v).to_le_bytes())
        .collect();
    let hdr = br#"{"w":{"dtype":"BF16","shape":[2],"data_offsets":[0,4]}}"#;
    let mut f = (hdr.len() as u64).to_le_bytes().to_vec();
    f.extend_from_slice(hdr);
    f.extend_from_slice(&bf);
    let map = vo_io::tensors::parse_safetensors(Path::new("bf.safetensors"), &f).unwrap();
    assert_eq!(map.get("w").unwrap().data, vec![1.5, -2.0]);
}

/// Each stage loads its own part: the encoder without the LSTM's tensors and the reverse, and
/// the names check finds a tensor that belongs to neither without reading any weights.
#[test]
fn parts_load_alone_and_stray_tensors_are_named() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("m");
    write(&dir, &fresh(Preset::Paper), Preset::Paper);
    let whole = DeepVo::load(&dir).unwrap();
    let (_, enc) = vo_engine::load_encoder(&dir).unwrap();
    let (_, lstm) = vo_engine::load_lstm(&dir).unwrap();
    assert_eq!(enc.layers.len(), whole.encoder.layers.len());
    assert_eq!(enc.layers[8].weight, whole.encoder.layers[8].weight);
    assert_eq!(lstm.layers[0].w_ih, whole.lstm.layers[0].w_ih);
    vo_engine::model::check_names(&dir).unwrap();
    let mut extra = fresh(Preset::Paper);
    extra.insert("decoder.weight", Tensor::new(vec![2], vec![0.0; 2]));
    write(&dir, &extra, Preset::Paper);
    let e = vo_engine::model::check_names(&dir).unwrap_err().to_string();
    assert!(
        e.contains("\"decoder.weight\": unexpected") && e.contains("model.safetensors"),
        "{e}"
    );
    // A wrong shape in the LSTM part is found by the LSTM's loader, not the encoder's.
    let mut shape = fresh(Preset::Paper);
    shape.insert("rnn.weight_hh_l1", Tensor::new(vec![32, 7], vec![0.0; 224]));
    write(&dir, &shape, Preset::Paper);
    vo_engine::load_encoder(&dir).unwrap();
    let e = vo_engine::load_lstm(&dir).err().unwrap().to_string();
    assert!(e.contains("rnn.weight_hh_l1") && e.contains("wrong shape"), "{e}");
}
