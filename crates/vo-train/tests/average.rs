//! `vo-train --average`: the model kept is the weights' moving average, the checkpoint the raw
//! weights training goes on from, and the average travels in the checkpoint's state.

use std::path::Path;
use std::process::Command;
use vo_io::tensors::read_safetensors;
use vo_synth::{Drive, SynthConfig};

fn train(dir: &Path, extra: &[&str]) -> std::process::Output {
    let seq = dir.join("a");
    if !seq.exists() {
        let d = Drive::generate(SynthConfig {
            width: 192,
            height: 64,
            frames: 24,
            seed: 3,
        })
        .unwrap();
        d.write_sequence(&seq, 2, &|| {}).unwrap();
    }
    let s = seq.to_str().unwrap();
    Command::new(env!("CARGO_BIN_EXE_vo-train"))
        .args(["--train", s, "--val", s, "--hidden", "8", "--channel-div", "4"])
        .args(["--window-only", "--seq-len", "5", "--stride", "2", "--batch", "2"])
        .args(["--out", dir.join("m").to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap()
}

fn linear_bias(model: &Path) -> Vec<f32> {
    let t = read_safetensors(&model.join("model.safetensors")).unwrap();
    t.get("linear.bias").unwrap().data.clone()
}

#[test]
fn the_model_kept_is_the_average_and_the_checkpoint_the_raw_weights() {
    let d = tempfile::tempdir().unwrap();
    let o = train(d.path(), &["--epochs", "1", "--average", "0.9"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (kept, raw) = (
        linear_bias(&d.path().join("m")),
        linear_bias(&d.path().join("m/checkpoint")),
    );
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("m/checkpoint/train_state.json")).unwrap())
            .unwrap();
    let avg = &state["optimizer"]["average"];
    let last: Vec<f32> = avg["weights"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    println!("linear.bias kept {kept:?}, raw {raw:?}, steps {}", avg["steps"]);
    assert_eq!(kept, last, "the model written is not the average in the checkpoint");
    assert_ne!(
        kept, raw,
        "the average equals the raw weights after {} steps",
        avg["steps"]
    );
    assert!(avg["steps"].as_u64().unwrap() >= 4);

    // Resumed, the average goes on from where it was, not afresh from the raw weights.
    let o = train(d.path(), &["--epochs", "2", "--average", "0.9", "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("m/checkpoint/train_state.json")).unwrap())
            .unwrap();
    let steps = state["optimizer"]["average"]["steps"].as_u64().unwrap();
    assert_eq!(steps, 2 * avg["steps"].as_u64().unwrap(), "steps after resuming");
}

#[test]
fn a_decay_outside_zero_to_one_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let o = train(d.path(), &["--epochs", "1", "--average", "1.5"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--average") && e.contains("1.5 is not in [0, 1)"), "{e}");
}
