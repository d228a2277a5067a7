//! Helpers shared by the pipeline tests: a small model, synthetic frames, the reference run and
//! the daemon as a real process.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig, frame_name};

/// A freshly initialised deepvo-pytorch model of `h x w`, hidden `hidden`, in `dir/model`.
pub fn model(dir: &Path, h: usize, w: usize, hidden: usize, seed: u64) -> PathBuf {
    let cfg = ModelConfig::new(Preset::DeepVoPytorch, h, w, hidden);
    let m = dir.join("model");
    ModelDir::write(&m, &cfg, &DeepVo::init_tensors(&cfg, seed, true), StoreAs::F32).unwrap();
    m
}

pub fn drive(width: u32, height: u32, frames: usize, seed: u64) -> Drive {
    Drive::generate(SynthConfig {
        width,
        height,
        frames,
        seed,
    })
    .unwrap()
}

/// Frames `0..n` of `dr` as `000000.png ...` in `dir`.
pub fn write_frames(dr: &Drive, dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    let mut buf = Vec::new();
    for k in 0..dr.len() {
        dr.write_png(k, &dir.join(frame_name(k)), &mut buf).unwrap();
    }
}

/// The in-process reference trajectory of an image folder (what `vo-infer` writes; its own
/// test in vo-engine shows the binary writes exactly this).
pub fn vo_infer(model: &Path, images: &Path, out: &Path) {
    let t = vo_engine::offline::infer_folder(model, images, 2, Default::default(), Default::default()).unwrap();
    std::fs::write(out, t.kitti_text()).unwrap();
}

/// `vo-daemon run` on `camera`, exiting after `idle_s` seconds without input.
pub fn daemon(camera: &Path, model: &Path, out: &Path, idle_s: f64, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vo-daemon"));
    c.args([
        "run",
        "--camera-dir",
        camera.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
    ])
    .args([
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
        "--exit-after-idle",
        &idle_s.to_string(),
    ])
    .args(extra)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    c
}

/// Waits for a spawned daemon, failing the test after `limit`.
pub fn finish(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("daemon did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The records of a run's event log.
pub fn events(out: &Path) -> Vec<vo_daemon::records::EventRecord> {
    vo_daemon::records::read_events(&out.with_extension("events.jsonl")).unwrap()
}

/// The error text of each record that has one, by file.
pub fn errors(out: &Path) -> Vec<(String, String)> {
    events(out)
        .into_iter()
        .filter_map(|e| match e.what {
            vo_daemon::records::Event::Error { error, .. } => Some((e.file, error)),
            vo_daemon::records::Event::Pose(_) => None,
        })
        .collect()
}

/// `vo-daemon status --out OUT --json`.
pub fn status(out: &Path) -> vo_daemon::records::Status {
    let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["status", "--json", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "status: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Lines written to a file so far (0 when it does not exist yet).
pub fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).map(|t| t.lines().count()).unwrap_or(0)
}

/// Processes whose parent is `pid` (from /proc/<p>/stat: the field after the command).
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        let Some(close) = stat.rfind(')') else { continue };
        if stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse::<u32>().ok())
            == Some(pid)
        {
            out.push(p);
        }
    }
    out
}

/// The stage child of `daemon` whose command line names `stage`.
pub fn stage_pid(daemon: u32, stage: &str) -> u32 {
    children_of(daemon)
        .into_iter()
        .find(|p| {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            cmd.split(|b| *b == 0).any(|a| a == stage.as_bytes())
        })
        .unwrap_or_else(|| panic!("no {stage} stage"))
}

/// An external stage: a script at `dir/name` that appends `name` to `marker` and runs the
/// built-in `vo-stage` (so its numbers are the built-in's, and the test sees it ran).
pub fn recording_stage(dir: &Path, name: &str, marker: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    let stage = Path::new(env!("CARGO_BIN_EXE_vo-daemon")).with_file_name("vo-stage");
    let text = format!(
        "#!/bin/sh\necho {name} >> '{}'\nexec '{}' \"$@\"\n",
        marker.display(),
        stage.display()
    );
    std::fs::write(&p, text).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// kill -9 of `pid` (a daemon or stage this test started).
pub fn kill9(pid: u32) {
    // SAFETY: kill(2) on a pid the test started (or its child).
    unsafe {
        libc::kill(pid as i32, libc::SIGKILL);
    }
}

/// Waits until `out` has `n` rows, failing if the daemon ends first or nothing moves.
pub fn wait_lines(out: &Path, n: usize, child: &mut Child) {
    let start = Instant::now();
    while lines(out) < n {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress to {n} poses");
        assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits until every stage of the daemon `child` writing `out` is connected.
pub fn wait_ready(out: &Path, child: &mut Child) {
    let start = Instant::now();
    loop {
        assert!(child.try_wait().unwrap().is_none(), "daemon ended early");
        let o = Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
            .args(["status", "--json", "--out"])
            .arg(out)
            .output()
            .unwrap();
        if let Ok(st) = serde_json::from_slice::<vo_daemon::records::Status>(&o.stdout)
            && st.running
            && st.pid == child.id()
            && st.stages.iter().all(|s| s.state == "running")
        {
            return;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "stages never ready");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// An executable script at `p`.
pub fn executable(p: &Path, text: &str) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(p, text).unwrap();
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// The files at `a` and `b` hold the same text (a trajectory against its reference).
#[track_caller]
pub fn assert_same_text(a: &Path, b: &Path) {
    assert_eq!(std::fs::read_to_string(a).unwrap(), std::fs::read_to_string(b).unwrap());
}

/// `vo-daemon swap STAGE --impl IMP --out OUT`, waiting for the answer.
pub fn swap(out: &Path, stage: &str, imp: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vo-daemon"))
        .args(["swap", stage, "--impl"])
        .arg(imp)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}
