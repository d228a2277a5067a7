//! Overfitting sanity on real frames: `vo-train` on the 51-frame KITTI 06 clip alone drives
//! the training loss close to zero (skipped without ../shared/data).

use std::process::Command;
use vo_tests::{bin, shared_data};

#[test]
fn training_on_the_kitti06_clip_alone_reaches_near_zero_loss() {
    let Some(data) = shared_data("kitti06_overfit") else {
        return;
    };
    let clip = data.join("kitti06-clip");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("model");
    let c = clip.to_str().unwrap();
    let o = Command::new(bin("vo-train"))
        .args([
            "--train", c, "--val", c, "--height", "64", "--width", "192", "--hidden", "32",
        ])
        .args([
            "--channel-div",
            "4",
            "--optimizer",
            "adam",
            "--lr",
            "0.0005",
            "--dropout",
            "0",
            "--window-only",
        ])
        .args([
            "--seq-len",
            "5",
            "--stride",
            "1",
            "--batch",
            "4",
            "--epochs",
            "40",
            "--patience",
            "40",
        ])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "vo-train: {}", String::from_utf8_lossy(&o.stderr));
    let train: Vec<f64> = std::fs::read_to_string(out.join("loss.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let (first, last) = (train[0], *train.last().unwrap());
    println!(
        "KITTI 06 clip, training loss: epoch 1 {first:.5} (≈ the mean-motion predictor: the head starts there), epoch {} {last:.6} ({:.1} %)",
        train.len(),
        100.0 * last / first
    );
    // The clip drives almost straight, so the mean motion is already close; "near zero" is
    // measured against it: the model must explain 90 % of what the mean leaves.
    assert!(last < 0.1 * first, "training loss {train:?}");
}
