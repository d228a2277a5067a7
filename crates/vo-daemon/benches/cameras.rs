//! Several cameras on one daemon, against one daemon per camera on the same machine:
//! `cargo bench -p vo-daemon --bench cameras -- [W H HIDDEN FRAMES]` (default 608 184 1000 30
//! frames per camera, each camera a backlog of its own drive). Prints, for 1, 2 and 4 cameras,
//! total frames/s, the LSTM's time per frame, the largest batch and the peak RSS of all the
//! processes together (sampled every 50 ms), for the shared daemon and for N separate ones run
//! at once. Then fairness on a small model: a live 10 Hz camera's latency alone and beside a
//! camera with a 1000-file backlog. `VO_BENCH_ONLY=scaling|fairness` runs one part.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use vo_engine::DeepVo;
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig, frame_name};

fn pct(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn now_ns() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as f64
}

fn model(dir: &Path, h: usize, w: usize, hidden: usize) -> PathBuf {
    let cfg = ModelConfig::new(Preset::Paper, h, w, hidden);
    let m = dir.join(format!("model-{w}x{h}-{hidden}"));
    ModelDir::write(&m, &cfg, &DeepVo::init_tensors(&cfg, 1, false), StoreAs::F32).unwrap();
    m
}

/// `frames` of drive `seed` as PNGs in `dir`.
fn render(dir: &Path, frames: usize, seed: u64, (width, height): (u32, u32)) {
    std::fs::create_dir_all(dir).unwrap();
    let drive = Drive::generate(SynthConfig {
        width,
        height,
        frames,
        seed,
    })
    .unwrap();
    let mut buf = Vec::new();
    for k in 0..frames {
        drive.write_png(k, &dir.join(frame_name(k)), &mut buf).unwrap();
    }
}

/// One daemon serving `cams` (name, folder) into `out`.
fn shared(model: &Path, cams: &[(String, PathBuf)], out: &Path, idle_s: u32) -> Command {
    let mut c = Command::new(common::daemon_exe());
    c.arg("run").arg("--model").arg(model).arg("--out-dir").arg(out);
    for (name, dir) in cams {
        c.arg("--camera").arg(format!("{name}={}", dir.display()));
    }
    c.args(["--exit-after-idle", &idle_s.to_string(), "--threads", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// RSS (KiB) of `pid` and its children.
fn tree_rss(pid: u32) -> u64 {
    let rss = |p: u32| -> u64 {
        std::fs::read_to_string(format!("/proc/{p}/status"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
            })
            .unwrap_or(0)
    };
    rss(pid) + common::children_of(pid).into_iter().map(rss).sum::<u64>()
}

/// Waits for every child, sampling the RSS of all their trees together; returns its peak (MB).
fn wait_all(mut children: Vec<Child>) -> f64 {
    let mut peak = 0;
    while !children.is_empty() {
        peak = peak.max(children.iter().map(|c| tree_rss(c.id())).sum::<u64>());
        children.retain_mut(|c| match c.try_wait().unwrap() {
            Some(st) => {
                assert!(st.success(), "a daemon failed: {st}");
                false
            }
            None => true,
        });
        std::thread::sleep(Duration::from_millis(50));
    }
    peak as f64 / 1024.0
}

/// Frames/s over all event logs (first file taken to last pose written), the LSTM's time per
/// frame (p50) and the largest batch.
fn rates(logs: &[PathBuf]) -> (f64, f64, f64) {
    let ev: Vec<_> = logs
        .iter()
        .flat_map(|l| vo_daemon::records::read_events(l).unwrap())
        .filter_map(|e| e.pose().cloned())
        .collect();
    let taken = ev
        .iter()
        .map(|p| p.written_ns as f64 - p.latency_ms * 1e6)
        .fold(f64::MAX, f64::min);
    let last = ev.iter().map(|p| p.written_ns as f64).fold(0.0, f64::max);
    let lstm: Vec<f64> = ev.iter().filter(|p| p.lstm_ms > 0.0).map(|p| p.lstm_ms).collect();
    let batch = ev.iter().map(|p| p.lstm_batch as f64).fold(0.0, f64::max);
    (ev.len() as f64 / ((last - taken) * 1e-9), pct(&lstm, 0.5), batch)
}

fn scaling(work: &Path, m: &Path) {
    println!("cameras  set-up                 frames/s  LSTM ms/frame  max batch  peak RSS MB");
    for count in [1, 2, 4] {
        let cams: Vec<(String, PathBuf)> = (0..count)
            .map(|k| (format!("c{k}"), work.join(format!("cam{k}"))))
            .collect();
        let out = work.join(format!("shared-{count}"));
        let peak = wait_all(vec![shared(m, &cams, &out, 3).spawn().unwrap()]);
        let logs: Vec<PathBuf> = cams
            .iter()
            .map(|(n, _)| out.join(format!("{n}.events.jsonl")))
            .collect();
        let (fps, lstm, batch) = rates(&logs);
        println!("{count:>7}  one daemon             {fps:>8.2}  {lstm:>13.2}  {batch:>9}  {peak:>11.0}");
        let mut logs = Vec::new();
        let children = cams
            .iter()
            .map(|(n, dir)| {
                let t = work.join(format!("apart-{count}-{n}.txt"));
                logs.push(t.with_extension("events.jsonl"));
                common::run_command(dir, m, &t, 3, 2)
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let peak = wait_all(children);
        let (fps, lstm, batch) = rates(&logs);
        println!("{count:>7}  {count} separate daemon(s) {fps:>8.2}  {lstm:>13.2}  {batch:>9}  {peak:>11.0}");
    }
}

/// The live camera's latency (file appeared → pose written) p50 and p99, with `flood`
/// files already waiting in a second camera's folder.
fn live_latency(work: &Path, m: &Path, src: &Path, flood: Option<&Path>, n: usize) -> (f64, f64) {
    let tag = if flood.is_some() { "beside" } else { "alone" };
    let live = work.join(format!("live-{tag}"));
    std::fs::create_dir_all(&live).unwrap();
    let put = |k: usize| -> f64 {
        let tmp = work.join(format!(".{tag}.part"));
        std::fs::copy(src.join(frame_name(k)), &tmp).unwrap();
        std::fs::rename(&tmp, live.join(frame_name(k))).unwrap();
        now_ns()
    };
    let mut appeared = vec![put(0)];
    let mut cams = vec![("live".to_owned(), live.clone())];
    if let Some(f) = flood {
        cams.push(("flood".to_owned(), f.to_owned()));
    }
    let out = work.join(format!("fair-{tag}"));
    let child = shared(m, &cams, &out, 3).spawn().unwrap();
    let traj = out.join("live.txt");
    let start = Instant::now();
    while std::fs::read_to_string(&traj).map_or(0, |s| s.lines().count()) < 1 {
        assert!(start.elapsed() < Duration::from_secs(60), "no first pose");
        std::thread::sleep(Duration::from_millis(2));
    }
    let t0 = Instant::now();
    for k in 1..n {
        std::thread::sleep(Duration::from_secs_f64(k as f64 / 10.0).saturating_sub(t0.elapsed()));
        appeared.push(put(k));
    }
    wait_all(vec![child]);
    let ev = vo_daemon::records::read_events(&out.join("live.events.jsonl")).unwrap();
    let lat: Vec<f64> = ev[1..]
        .iter()
        .zip(&appeared[1..])
        .map(|(e, a)| (e.pose().unwrap().written_ns as f64 - a) * 1e-6)
        .collect();
    (pct(&lat, 0.5), pct(&lat, 0.99))
}

fn fairness(work: &Path) {
    let m = model(work, 64, 128, 16);
    let src = work.join("fair-src");
    render(&src, 40, 8, (192, 64));
    let flood = work.join("flood");
    render(&flood, 1000, 9, (192, 64));
    let (a50, a99) = live_latency(work, &m, &src, None, 40);
    let (b50, b99) = live_latency(work, &m, &src, Some(&flood), 40);
    println!("fairness (128x64 model, hidden 16): a live 10 Hz camera, file appeared -> pose written");
    println!("  alone:                              p50 {a50:.1} ms, p99 {a99:.1} ms");
    println!(
        "  beside a camera with 1000 waiting:  p50 {b50:.1} ms, p99 {b99:.1} ms  (p99 {:.2}x alone)",
        b99 / a99
    );
}

fn main() {
    let a: Vec<usize> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (w, h, hidden, frames) = (
        *a.first().unwrap_or(&608),
        *a.get(1).unwrap_or(&184),
        *a.get(2).unwrap_or(&1000),
        *a.get(3).unwrap_or(&30),
    );
    common::daemon_exe();
    common::print_cpu();
    let d = tempfile::tempdir().unwrap();
    let m = model(d.path(), h, w, hidden);
    for k in 0..4 {
        render(&d.path().join(format!("cam{k}")), frames, 30 + k as u64, (640, 192));
    }
    println!("{frames} frames per camera (640x192 PNG) -> model {w}x{h}, hidden {hidden}, 2 threads per stage");
    // `VO_BENCH_ONLY=scaling|fairness` runs one part.
    let only = std::env::var("VO_BENCH_ONLY").ok();
    if only.as_deref() != Some("fairness") {
        scaling(d.path(), &m);
    }
    if only.as_deref() != Some("scaling") {
        fairness(d.path());
    }
}
