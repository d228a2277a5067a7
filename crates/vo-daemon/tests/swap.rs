//! Swapping stages mid-stream on a 300-frame drive: the CNN, then the LSTM, to external
//! executables (wrappers that record that they ran, then run the built-in stage). The swaps
//! really happen (each wrapper's record, the daemon's answers, its status), the trajectory
//! equals the no-swap run to the last digit, no frame is missing or repeated, and the gap in
//! output at each swap is reported. A swap to a file that may not run is refused before
//! anything drains.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The built-in stage executable next to the daemon.
fn vo_stage() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_vo-daemon")).with_file_name("vo-stage")
}

/// An executable stage that appends one line to `marker` per start, then runs `vo-stage`.
fn wrapper(dir: &Path, name: &str, marker: &Path) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        format!(
            "#!/bin/sh\necho \"$@\" >> '{}'\nexec '{}' \"$@\"\n",
            marker.display(),
            vo_stage().display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

#[test]
fn swap_cnn_then_lstm_to_external_stages_changes_no_digit() {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 64, 8, 8);
    let cam = d.path().join("cam");
    let n = 300;
    common::write_frames(&common::drive(128, 64, n, 61), &cam);
    let reference = d.path().join("ref.txt");
    common::vo_infer(&m, &cam, &reference);
    let marker = d.path().join("ran.txt");
    let cnn = wrapper(d.path(), "my-cnn", &marker);
    let lstm = wrapper(d.path(), "my-lstm", &marker);
    let not_exe = d.path().join("not-executable");
    std::fs::write(&not_exe, b"#!/bin/sh\n").unwrap();
    let out = d.path().join("traj.txt");
    let child = common::daemon(&cam, &m, &out, 3.0, &[]).spawn().unwrap();
    let start = Instant::now();
    for (stage, imp, at) in [("cnn", &cnn, 80), ("lstm", &lstm, 180)] {
        while common::lines(&out) < at {
            assert!(
                start.elapsed() < Duration::from_secs(180),
                "no progress before swapping {stage}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let bad = common::swap(&out, stage, &not_exe);
        assert!(!bad.status.success(), "a non-executable file is refused");
        assert!(
            String::from_utf8_lossy(&bad.stderr).contains("not executable"),
            "{}",
            String::from_utf8_lossy(&bad.stderr)
        );
        let o = common::swap(&out, stage, imp);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("now runs"));
        let st = common::status(&out);
        let s = st.stages.iter().find(|s| s.stage.to_string() == stage).unwrap();
        assert_eq!(s.implementation, imp.display().to_string());
    }
    let o = common::finish(child, Duration::from_secs(240));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    let ran = std::fs::read_to_string(&marker).unwrap();
    assert_eq!(ran.lines().filter(|l| l.contains(" cnn ")).count(), 2, "{ran}");
    assert_eq!(ran.lines().filter(|l| l.contains(" lstm ")).count(), 1, "{ran}");
    common::assert_same_text(&out, &reference);
    let ev = common::events(&out);
    let frames: Vec<u64> = ev.iter().map(|e| e.frame).collect();
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
    let t: Vec<f64> = ev.iter().map(|e| e.pose().unwrap().written_ns as f64 * 1e-6).collect();
    let mut gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    println!(
        "output gaps: median {:.1} ms, the two largest (the swaps) {:.0} ms and {:.0} ms",
        gaps[gaps.len() / 2],
        gaps[gaps.len() - 1],
        gaps[gaps.len() - 2]
    );
}

/// The implementation a stage ran on each frame, from the event log.
fn implementations(out: &Path, stage: &str) -> Vec<String> {
    let pick = |p: &vo_daemon::records::PoseEvent| match stage {
        "cnn" => p.cnn_impl.clone(),
        _ => p.lstm_impl.clone(),
    };
    common::events(out).iter().map(|e| pick(e.pose().unwrap())).collect()
}

/// A swap between built-in implementations that changes the arithmetic, at about frame 60.
/// Every frame is written once; the event log says which implementation computed each frame
/// (`from` up to the swap, `to` after it); the trajectory equals, byte for byte, an in-process
/// stream that switches at the same frame (so the frames after the swap are exactly what `to`
/// computes from that point of the stream, the LSTM state handed over); and it differs from
/// `from` alone.
fn swap_builtin_mid_stream(stage: &str, from: &str, to: &str) {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 9);
    let cam = d.path().join("cam");
    let n = 160;
    common::write_frames(&common::drive(192, 64, n, 62), &cam);
    let out = d.path().join("traj.txt");
    let flag = format!("--{stage}-impl");
    let child = common::daemon(&cam, &m, &out, 3.0, &[flag.as_str(), from])
        .spawn()
        .unwrap();
    let start = Instant::now();
    while common::lines(&out) < 60 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    let o = common::swap(&out, stage, Path::new(to));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::finish(child, Duration::from_secs(240));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames: Vec<u64> = common::events(&out).iter().map(|e| e.frame).collect();
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
    let imps = implementations(&out, stage);
    let at = imps
        .iter()
        .position(|i| i == to)
        .expect("frames after the swap ran the new one");
    assert!(
        at >= 60 && imps[..at].iter().all(|i| i == from) && imps[at..].iter().all(|i| i == to),
        "{imps:?}"
    );
    let want = in_process(&m, &cam, stage, (from, to), at);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), want);
    // And the swap made a difference: `from` alone writes other digits after it.
    let alone = in_process(&m, &cam, stage, (from, from), at);
    assert_eq!(
        alone.lines().take(at).collect::<Vec<_>>(),
        want.lines().take(at).collect::<Vec<_>>()
    );
    assert_ne!(alone, want, "{from} and {to} differ in the last digits");
    println!(
        "{stage} swapped at frame {at}: {at} frames by {from}, {} by {to}, trajectory exact",
        n - at
    );
}

/// KITTI rows of an in-process stream whose `stage` runs `imps.0` up to frame `at`, then `imps.1`.
fn in_process(m: &Path, cam: &Path, stage: &str, imps: (&str, &str), at: usize) -> String {
    use vo_engine::{CnnImpl, LstmImpl};
    let model = vo_engine::DeepVo::load(m).unwrap();
    let mut dec = model.decoder().unwrap();
    let (mut cnn, mut lstm) = (CnnImpl::default(), LstmImpl::default());
    let set = |name: &str, cnn: &mut CnnImpl, lstm: &mut LstmImpl| match stage {
        "cnn" => *cnn = name.parse().unwrap(),
        _ => *lstm = name.parse().unwrap(),
    };
    set(imps.0, &mut cnn, &mut lstm);
    let mut stream = vo_engine::Stream::new(
        cnn.build(model.encoder.clone()).unwrap(),
        lstm.build(model.lstm.clone()).unwrap(),
        2,
    );
    set(imps.1, &mut cnn, &mut lstm);
    let mut frame = vec![0.0; model.config.frame_size().unwrap().frame_len()];
    let mut rows = String::new();
    for (k, p) in vo_io::dataset::list_images(cam).unwrap().iter().enumerate() {
        if k == at {
            stream.set_cnn(cnn.build(model.encoder.clone()).unwrap());
            stream.set_lstm(lstm.build(model.lstm.clone()).unwrap());
        }
        dec.decode_file(p, &mut frame).unwrap();
        rows += &(vo_io::poses::format_kitti_row(&stream.push(&frame).unwrap().pose) + "\n");
    }
    rows
}

#[test]
fn swap_from_reference_to_fast_cnn_changes_the_arithmetic_at_a_frame_boundary() {
    swap_builtin_mid_stream("cnn", "reference", "fast");
}

#[test]
fn swap_from_f32_to_f16_lstm_hands_the_state_over() {
    swap_builtin_mid_stream("lstm", "f32", "f16");
}

/// `fast` to `cnn` (a bf16 implementation) on a running daemon, exact on both sides of the
/// boundary, where the CPU runs it; refused at once, naming what it `needs`, below
/// `VO_ISA=avx512` (which rules out both) and where the CPU lacks it.
fn swap_from_fast_to(cnn: &str, needs: &str) {
    let d = tempfile::tempdir().unwrap();
    let m = common::model(d.path(), 64, 128, 16, 9);
    let o = common::daemon(
        &d.path().join("cam"),
        &m,
        &d.path().join("t.txt"),
        3.0,
        &["--cnn-impl", cnn],
    )
    .env("VO_ISA", "avx2")
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(&format!("needs {needs}")), "{err}");
    let imp: vo_engine::CnnImpl = cnn.parse().unwrap();
    if let Some(feature) = imp.missing() {
        vo_testkit::cpu_lacks(&format!("swap::fast_to_{cnn}"), feature);
        return;
    }
    swap_builtin_mid_stream("cnn", "fast", cnn);
}

#[test]
fn swap_from_fast_to_bf16_cnn_at_a_frame_boundary() {
    swap_from_fast_to("bf16", "AVX512-BF16");
}

#[test]
fn swap_from_fast_to_bf16_amx_cnn_at_a_frame_boundary() {
    swap_from_fast_to("bf16-amx", "AMX");
}
