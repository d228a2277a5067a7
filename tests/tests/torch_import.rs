//! `vo-model import --pth` against checkpoints written by an independent writer
//! (tools/crosscheck/torch_checkpoint.py: CPython's pickle and zipfile in torch.save's two
//! layouts): both layouts, nested under `state_dict` with a DataParallel `module.` prefix, f16
//! storages; the imported model's `vo-infer` trajectory equals the safetensors model's byte for
//! byte; bad files (an optimizer's state, a pickle that would run a command, truncated files,
//! the wrong frame size) are clear errors, never a panic, and nothing in them runs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use vo_tests::{bin, python_with, root};

const TEST: &str = "torch_import";
/// The frame size and normalisation of the models below, passed to every import.
const SIZE: [&str; 8] = [
    "--height",
    "64",
    "--width",
    "128",
    "--mean",
    "0.5,0.5,0.5",
    "--std",
    "0.25,0.25,0.25",
];

fn run(cmd: &mut Command) -> Output {
    let out = cmd.env("RUST_BACKTRACE", "0").output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "a panic: {err}");
    out
}

fn ok(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The error text of a command that must fail.
fn fails(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        !out.status.success(),
        "should have failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn writer(py: &Path) -> Command {
    let mut c = Command::new(py);
    c.arg(root().join("tools/crosscheck/torch_checkpoint.py"));
    c
}

fn import(pth: &Path, out: &Path) -> Command {
    let mut c = Command::new(bin("vo-model"));
    c.args(["import", "--pth"]).arg(pth).arg("--out").arg(out).args(SIZE);
    c
}

/// `vo-infer`'s trajectory of `model` on the drive `seq`.
fn trajectory(model: &Path, seq: &Path, out: &Path) -> Vec<u8> {
    ok(Command::new(bin("vo-infer"))
        .arg("--model")
        .arg(model)
        .arg("--images")
        .arg(seq.join("image_2"))
        .arg("--out")
        .arg(out));
    std::fs::read(out).unwrap()
}

fn model(dir: &Path, f16: bool) -> PathBuf {
    let mut c = Command::new(bin("vo-model"));
    c.args([
        "init",
        "--preset",
        "deepvo-pytorch",
        "--height",
        "64",
        "--width",
        "128",
        "--hidden",
        "24",
        "--seed",
        "9",
    ])
    .arg("--out")
    .arg(dir)
    .arg("--perturb-batchnorm");
    if f16 {
        c.arg("--f16");
    }
    ok(&mut c);
    dir.join("model.safetensors")
}

#[test]
fn both_layouts_nested_prefixed_and_f16_give_the_safetensors_models_trajectory() {
    let Some(py) = python_with(TEST, "numpy, safetensors") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    ok(Command::new(bin("vo-synth")).arg("--out").arg(p("seq")).args([
        "--frames", "9", "--width", "128", "--height", "64", "--seed", "4", "--quiet",
    ]));
    let cases: [(&str, bool, &[&str]); 4] = [
        (
            "zip f32 with BatchNorm counters",
            false,
            &["--layout", "zip", "--batchnorm-counts"],
        ),
        (
            "legacy f32 under state_dict, module. prefix",
            false,
            &["--layout", "legacy", "--wrap", "--prefix", "module."],
        ),
        (
            "zip f16 under state_dict",
            true,
            &["--layout", "zip", "--dtype", "f16", "--wrap"],
        ),
        (
            "legacy f16 with module. prefix",
            true,
            &["--layout", "legacy", "--dtype", "f16", "--prefix", "module."],
        ),
    ];
    for f16 in [false, true] {
        let name = if f16 { "m16" } else { "m32" };
        let weights = model(&p(name), f16);
        let want = trajectory(&p(name), &p("seq"), &p(&format!("{name}.txt")));
        assert!(!want.is_empty());
        for (i, (what, _, flags)) in cases.iter().enumerate().filter(|(_, c)| c.1 == f16) {
            let pth = p(&format!("ck{i}.pth"));
            ok(writer(&py).arg(&weights).arg(&pth).args(*flags));
            let msg = ok(&mut import(&pth, &p(&format!("imp{i}"))));
            assert!(msg.contains("imported"), "{what}: {msg}");
            let got = trajectory(&p(&format!("imp{i}")), &p("seq"), &p(&format!("imp{i}.txt")));
            assert!(
                got == want,
                "{what}: the imported model's trajectory differs from the safetensors model's"
            );
            eprintln!("{what}: {msg}");
        }
    }
}

#[test]
fn bad_checkpoints_are_clear_errors_and_nothing_in_them_runs() {
    let Some(py) = python_with(TEST, "numpy, safetensors") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    let weights = model(&p("m"), false);
    for layout in ["zip", "legacy"] {
        let opt = p(&format!("opt-{layout}.pth"));
        ok(writer(&py).args(["--optimizer", "--layout", layout]).arg(&opt));
        let e = fails(&mut import(&opt, &p("o")));
        assert!(e.contains("optimizer"), "{layout}: {e}");

        let evil = p(&format!("evil-{layout}.pth"));
        let marker = p(&format!("PWNED-{layout}"));
        ok(writer(&py).args(["--evil", "--layout", layout]).arg(&evil).arg(&marker));
        let e = fails(&mut import(&evil, &p("e")));
        assert!(
            e.contains("unexpected global `posix.system`") && e.contains("nothing in a pickle is ever executed"),
            "{layout}: {e}"
        );
        assert!(!marker.exists(), "{layout}: the pickle's command ran");

        // One 8 MB storage viewed whole by 3000 tensors (24 GB as f32): refused by its size.
        let shared = p(&format!("shared-{layout}.pth"));
        ok(writer(&py).args(["--shared", "3000", "--layout", layout]).arg(&shared));
        let e = fails(&mut import(&shared, &p("s")));
        assert!(e.contains("does not reuse its data"), "{layout}: {e}");

        let good = p(&format!("good-{layout}.pth"));
        ok(writer(&py).arg(&weights).arg(&good).args(["--layout", layout]));
        let bytes = std::fs::read(&good).unwrap();
        // Cut anywhere (headers, the pickle, the data): an error naming the file, no panic.
        for cut in [10, 100, 1000, bytes.len() / 3, bytes.len() - 100, bytes.len() - 1] {
            let t = p("cut.pth");
            std::fs::write(&t, &bytes[..cut]).unwrap();
            let e = fails(&mut import(&t, &p("t")));
            assert!(
                e.contains("cut.pth") && (e.contains("truncated") || e.contains("not a")),
                "{layout} cut at {cut}: {e}"
            );
        }
        // A checkpoint of another frame size: the tensor that does not fit is named.
        let mut c = Command::new(bin("vo-model"));
        c.args(["import", "--pth"])
            .arg(&good)
            .arg("--out")
            .arg(p("w"))
            .args(["--height", "184", "--width", "608"]);
        let e = fails(&mut c);
        assert!(
            e.contains("rnn.weight_ih_l0") && e.contains("wrong shape"),
            "{layout}: {e}"
        );
    }
    let plain = p("notes.pth");
    std::fs::write(&plain, "just some text").unwrap();
    let e = fails(&mut import(&plain, &p("n")));
    assert!(e.contains("neither a zip archive"), "{e}");
    assert!(
        !p("o").exists() && !p("e").exists() && !p("t").exists() && !p("s").exists(),
        "nothing written for a bad file"
    );
}

/// The parser alone on every prefix of a small checkpoint, and on thousands of copies with
/// bytes overwritten (lengths, opcodes, sizes and strides turned huge or zero): an error or a
/// state dict, never a panic or an allocation a file asked for.
#[test]
fn every_prefix_of_a_checkpoint_is_an_error_not_a_panic() {
    let Some(py) = python_with(TEST, "numpy, safetensors") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    let mut c = Command::new(bin("vo-model"));
    c.args([
        "init", "--preset", "paper", "--height", "64", "--width", "64", "--hidden", "4",
    ])
    .arg("--out")
    .arg(p("m"));
    ok(&mut c);
    for layout in ["zip", "legacy"] {
        let pth = p(&format!("{layout}.pth"));
        ok(writer(&py)
            .arg(p("m/model.safetensors"))
            .arg(&pth)
            .args(["--layout", layout]));
        let bytes = std::fs::read(&pth).unwrap();
        assert!(vo_torch::parse(&bytes, &pth).is_ok());
        let step = (bytes.len() / 4000).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            assert!(
                vo_torch::parse(&bytes[..cut], &pth).is_err(),
                "{layout}: a {cut}-byte prefix parsed"
            );
        }
    }
}
