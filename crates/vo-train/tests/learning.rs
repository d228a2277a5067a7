//! DeepVO learns with `vo-train`'s defaults: trained on synthetic drives (six seeds) with only
//! the required flags (and a narrow model: Table I's channels / 4, hidden 32, to stay inside
//! CI's minutes), validated on two others, evaluated on one more it never saw. The defaults
//! train windows first, then carry the LSTM state along tracks, as inference carries it.
//! Asserted: validation loss below half its first-epoch value (the head starts at the mean
//! motion, so that is learning, not unlearning an offset), and on the held-out drive a lower
//! KITTI t_rel than a baseline that predicts the training set's mean relative pose at every
//! step (both printed). Also: bad input gives clear errors.

use std::path::Path;
use std::process::Command;
use vo_engine::DeepVo;
use vo_io::Se3;
use vo_io::dataset::SequenceDir;
use vo_io::geometry::{PoseVector, integrate_vectors, relative_vectors};
use vo_synth::{Drive, SynthConfig};

fn render(dir: &Path, seed: u64, frames: usize) {
    let d = Drive::generate(SynthConfig {
        width: 192,
        height: 64,
        frames,
        seed,
    })
    .unwrap();
    d.write_sequence(dir, 2, &|| {}).unwrap();
}

fn t_rel(gt: &[Se3], est: &[Se3]) -> f64 {
    vo_eval::kitti::evaluate(gt, est, Path::new("gt")).unwrap().t_rel_pct
}

#[test]
fn with_its_defaults_it_learns_and_beats_the_mean_motion_baseline() {
    let d = tempfile::tempdir().unwrap();
    let train_seeds = [1u64, 2, 3, 4, 8, 9];
    for s in 1..=9 {
        render(&d.path().join(format!("d{s}")), s, if s == 6 { 250 } else { 150 });
    }
    let p = |s: &str| d.path().join(s).to_str().unwrap().to_owned();
    let out = d.path().join("model");
    let train = train_seeds.map(|s| p(&format!("d{s}"))).join(",");
    let st = Command::new(env!("CARGO_BIN_EXE_vo-train"))
        .args(["--train", &train, "--val", &format!("{},{}", p("d5"), p("d7"))])
        .args(["--height", "64", "--width", "192"])
        .args(["--hidden", "32", "--channel-div", "4", "--out", out.to_str().unwrap()])
        .args(["--epochs", "16"])
        .output()
        .unwrap();
    assert!(st.status.success(), "vo-train: {}", String::from_utf8_lossy(&st.stderr));
    let csv = std::fs::read_to_string(out.join("loss.csv")).unwrap();
    let val: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    println!("{csv}");
    let best = val.iter().cloned().fold(f64::INFINITY, f64::min);
    println!(
        "validation loss: first epoch {:.5}, best {best:.5} ({:.0} %)",
        val[0],
        100.0 * best / val[0]
    );
    assert!(best < 0.5 * val[0], "validation loss {val:?}");
    assert!(out.join("loss.png").exists() && out.join("checkpoint/train_state.json").exists());

    // Held-out drive through the trained model (the in-process engine that vo-infer runs),
    // the LSTM state carried over the whole drive.
    let model = DeepVo::load(&out).unwrap();
    let seq = SequenceDir::open(&d.path().join("d6"), None).unwrap();
    let run = vo_engine::offline::Offline {
        images: &seq.images,
        threads: 2,
        cnn: Default::default(),
        lstm: Default::default(),
    };
    let est = vo_engine::offline::infer(model, &run, &|| {}).unwrap().poses;
    let gt = seq.poses.clone().unwrap();
    // Baseline: the mean relative pose of the training drives, every step.
    let mut mean = [0.0f64; 6];
    let mut n = 0.0;
    for s in train_seeds {
        let poses = SequenceDir::open(&d.path().join(format!("d{s}")), None)
            .unwrap()
            .poses
            .unwrap();
        for v in relative_vectors(&poses) {
            mean.iter_mut().zip(v.0).for_each(|(m, x)| *m += x);
            n += 1.0;
        }
    }
    let mean = PoseVector(mean.map(|x| x / n));
    let base = integrate_vectors(Se3::IDENTITY, &vec![mean; gt.len() - 1]);
    let (ours, baseline) = (t_rel(&gt, &est), t_rel(&gt, &base));
    println!("held-out drive (seed 6, 250 frames): t_rel model {ours:.2} %, mean-motion baseline {baseline:.2} %");
    assert!(
        ours < baseline,
        "t_rel {ours:.2} % is not below the baseline's {baseline:.2} %"
    );
}

#[test]
fn bad_training_input_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    render(&d.path().join("a"), 1, 8);
    let a = d.path().join("a").to_str().unwrap().to_owned();
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_vo-train"))
            .args(args)
            .args([
                "--out",
                d.path().join("m").to_str().unwrap(),
                "--hidden",
                "8",
                "--epochs",
                "1",
            ])
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (c, e) = run(&["--train", &a, "--val", &a, "--width", "200"]);
    assert_eq!(c, Some(1));
    assert!(e.contains("multiples of 64"), "{e}");
    let empty = d.path().join("empty");
    std::fs::create_dir_all(empty.join("image_2")).unwrap();
    let (_, e) = run(&["--train", empty.to_str().unwrap(), "--val", &a]);
    assert!(e.contains("no PNG or JPEG"), "{e}");
    let (_, e) = run(&["--train", &a, "--val", &a, "--seq-len", "20"]);
    assert!(e.contains("no sub-sequence of 20 frames"), "{e}");
    // Resuming a checkpoint of another configuration is refused.
    let (c, e) = run(&["--train", &a, "--val", &a, "--seq-len", "5", "--stride", "4"]);
    assert_eq!(c, Some(0), "{e}");
    let o = Command::new(env!("CARGO_BIN_EXE_vo-train"))
        .args([
            "--train",
            &a,
            "--val",
            &a,
            "--seq-len",
            "5",
            "--stride",
            "4",
            "--resume",
        ])
        .args([
            "--out",
            d.path().join("m").to_str().unwrap(),
            "--hidden",
            "16",
            "--epochs",
            "2",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        e.contains("checkpoint") && e.contains("hidden 8") && e.contains("hidden 16"),
        "{e}"
    );
    // A corrupt image fails clearly, naming the file.
    std::fs::write(d.path().join("a/image_2/000003.png"), b"garbage").unwrap();
    let (_, e) = run(&["--train", &a, "--val", &a]);
    assert!(e.contains("000003.png"), "{e}");
}
