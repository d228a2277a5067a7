//! Per-stage and end-to-end throughput: each stage alone on recorded inputs, then the whole
//! pipeline (real processes) on the same frames as a backlog, with each LSTM implementation:
//! end-to-end frames/s against the slowest stage alone; then a live feed (a file renamed into
//! the camera folder every 100 ms) and the latency from each file appearing to its pose row.
//! `cargo build --release -p vo-daemon && cargo bench -p vo-daemon --bench pipeline --
//! [WIDTH HEIGHT HIDDEN FRAMES THREADS]` (default 608 184 1000 100 2); `VO_BENCH_LSTM=f16` for
//! one LSTM implementation, `VO_BENCH_DAEMON_ARGS` for more `vo-daemon run` flags.

mod common;

use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use vo_engine::{CnnImpl, DeepVo, LstmImpl};
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig, frame_name};

fn pct(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn ms_since(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

/// The decoded frames and the model, kept to time the CNN alone again next to each pipeline
/// run (this VM's speed moves between minutes; a ratio needs both sides from the same ones).
struct Recorded {
    model: DeepVo,
    frames: Vec<f32>,
    frame_len: usize,
}

impl Recorded {
    /// ms per pair of the default CNN alone, the faster of the two ways the CNN stage may
    /// take waiting pairs: one at a time on `threads`, or two at once apart (one encoder and
    /// thread each, [`vo_engine::encode_apart`]); the features.
    fn cnn_alone(&self, threads: usize) -> (String, Vec<f64>, Vec<f32>) {
        let fl = self.frame_len;
        let n = self.frames.len() / fl;
        let pair = |k: usize| vo_engine::Pair::stacked(&self.frames[(k - 1) * fl..(k + 1) * fl]);
        let cnn = CnnImpl::default().build(self.model.encoder.clone()).unwrap();
        let (name, fe) = (cnn.name(), cnn.feature_len());
        let encoders = [std::sync::Mutex::new(cnn.fork()), std::sync::Mutex::new(cnn)];
        let mut feats = vec![0.0f32; (n - 1) * fe];
        let mut together = Vec::new();
        for k in 1..n {
            let t0 = Instant::now();
            let mut e = encoders[0].lock().unwrap();
            e.encode(pair(k), &mut feats[(k - 1) * fe..k * fe], threads).unwrap();
            together.push(ms_since(t0));
        }
        let mut apart = Vec::new();
        let mut two = vec![0.0f32; 2 * fe];
        for k in (1..n - 1).step_by(2) {
            let t0 = Instant::now();
            let (a, b) = two.split_at_mut(fe);
            vo_engine::encode_apart(&encoders, &[pair(k), pair(k + 1)], vec![a, b]).unwrap();
            let per = ms_since(t0) / 2.0;
            apart.extend([per, per]);
        }
        let (a, o) = (pct(&apart, 0.5), pct(&together, 0.5));
        println!("CNN alone, ms per pair (p50): two pairs apart {a:.2}, one at a time on {threads} threads {o:.2}");
        let t = if a < o { apart } else { together };
        (format!("cnn {name}"), t, feats)
    }
}

/// Each stage alone on the recorded frames: ms per frame of decode, CNN (the default
/// implementation) and each LSTM implementation (one frame at a time).
fn stages_alone(mdir: &Path, cam: &Path, n: usize, threads: usize) -> (Recorded, Vec<(String, Vec<f64>)>) {
    let m = DeepVo::load(mdir).unwrap();
    let mut dec = m.decoder().unwrap();
    let fl = m.frame_size().unwrap().frame_len();
    let mut frames = vec![0.0f32; n * fl];
    let mut t_dec = Vec::new();
    for (k, f) in frames.chunks_exact_mut(fl).enumerate() {
        let t0 = Instant::now();
        dec.decode_file(&cam.join(frame_name(k)), f).unwrap();
        t_dec.push(ms_since(t0));
    }
    let rec = Recorded {
        model: m,
        frames,
        frame_len: fl,
    };
    let (name, t_cnn, feats) = rec.cnn_alone(threads);
    let fe = feats.len() / (n - 1);
    let m = &rec.model;
    let mut out = vec![("decode".to_string(), t_dec), (name, t_cnn)];
    for imp in LstmImpl::ALL {
        let lstm = imp.build(m.lstm.clone()).unwrap();
        let mut st = lstm.zero_state();
        let t: Vec<f64> = feats
            .chunks_exact(fe)
            .map(|f| {
                let t0 = Instant::now();
                lstm.step(f, &mut st, threads).unwrap();
                ms_since(t0)
            })
            .collect();
        out.push((format!("lstm {imp}"), t));
    }
    (rec, out)
}

/// The pose events of a finished run, as JSON values.
fn events(out: &Path) -> Vec<serde_json::Value> {
    vo_daemon::records::read_events(&out.with_extension("events.jsonl"))
        .unwrap()
        .iter()
        .map(|e| serde_json::to_value(e.pose().unwrap()).unwrap())
        .collect()
}

/// The whole pipeline on a backlog of `n` frames: throughput, not camera pacing. Returns
/// the steady-state frames/s.
fn backlog(cam: &Path, mdir: &Path, work: &Path, n: usize, threads: usize, lstm: LstmImpl, slowest: f64) -> f64 {
    println!("--- pipeline on a backlog of {n} frames, LSTM stage on {lstm}");
    let out = work.join(format!("traj-{lstm}.txt"));
    let t0 = Instant::now();
    let st = common::run_command(cam, mdir, &out, 3, threads)
        .args(["--lstm-impl", lstm.name()])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let wall = t0.elapsed().as_secs_f64();
    let ev = events(&out);
    assert_eq!(ev.len(), n);
    let col = |k: &str| ev[1..].iter().map(|e| e[k].as_f64().unwrap()).collect::<Vec<f64>>();
    println!("stage in pipeline p50 ms  p99 ms");
    for k in ["decode_ms", "cnn_ms", "lstm_ms"] {
        println!(
            "  {:<8} {:9.2} {:8.2}",
            &k[..k.len() - 3],
            pct(&col(k), 0.5),
            pct(&col(k), 0.99)
        );
    }
    // Steady state: from the first pose written after frame 0 to the last. The LSTM writes a
    // batch of poses at once (each fsynced, so a burst spans a few ms), so the frames of that
    // first burst do not count.
    let written = col("written_ns");
    let first_burst = written.iter().filter(|t| **t - written[0] < 50e6).count();
    let span = (written[written.len() - 1] - written[0]) * 1e-9;
    let e2e = (written.len() - first_burst) as f64 / span;
    println!(
        "end to end: {e2e:.2} frames/s (steady state, frames {}..{n}); slowest stage alone {:.2} frames/s; ratio {:.0} %; LSTM batch p50 {:.0}",
        first_burst + 1,
        1e3 / slowest,
        100.0 * e2e / (1e3 / slowest),
        pct(&col("lstm_batch"), 0.5)
    );
    // The whole backlog, fill and drain included: first file taken to last pose written.
    let taken = ev[0]["written_ns"].as_f64().unwrap() - ev[0]["latency_ms"].as_f64().unwrap() * 1e6;
    let whole = (n - 1) as f64 / ((written[written.len() - 1] - taken) * 1e-9);
    println!(
        "whole backlog: {whole:.2} frames/s ({:.0} % of the slowest stage alone); daemon wall {wall:.1} s incl. start and idle exit",
        100.0 * whole / (1e3 / slowest)
    );
    e2e
}

fn now_ns() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as f64
}

/// A live camera: frame 0 first (the daemon loads its model), then one file renamed into the
/// folder every `1/hz` s; latency = its pose row written - the file appearing.
fn live(src: &Path, mdir: &Path, work: &Path, n: usize, threads: usize, lstm: LstmImpl, hz: f64) {
    println!("--- live feed at {hz} Hz, {n} frames, LSTM stage on {lstm}");
    let cam = work.join(format!("live-{lstm}"));
    std::fs::create_dir_all(&cam).unwrap();
    let out = work.join(format!("live-{lstm}.txt"));
    let put = |k: usize| -> f64 {
        let tmp = cam.join(format!(".{}", frame_name(k)));
        std::fs::copy(src.join(frame_name(k)), &tmp).unwrap();
        std::fs::rename(&tmp, cam.join(frame_name(k))).unwrap();
        now_ns()
    };
    let mut appeared = vec![put(0)];
    let mut child = common::run_command(&cam, mdir, &out, 3, threads)
        .args(["--lstm-impl", lstm.name()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t_ready = Instant::now();
    while std::fs::read_to_string(&out).map_or(0, |s| s.lines().count()) < 1 {
        assert!(
            t_ready.elapsed() < Duration::from_secs(120),
            "the daemon wrote no first pose"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let t0 = Instant::now();
    for k in 1..n {
        let due = Duration::from_secs_f64(k as f64 / hz);
        std::thread::sleep(due.saturating_sub(t0.elapsed()));
        appeared.push(put(k));
    }
    assert!(child.wait().unwrap().success());
    let ev = events(&out);
    assert_eq!(ev.len(), n);
    let lat: Vec<f64> = ev[1..]
        .iter()
        .zip(&appeared[1..])
        .map(|(e, a)| (e["written_ns"].as_f64().unwrap() - a) * 1e-6)
        .collect();
    let within = lat.iter().filter(|l| **l <= 200.0).count();
    let seen: Vec<f64> = ev[1..].iter().map(|e| e["latency_ms"].as_f64().unwrap()).collect();
    let col = |k: &str| ev[1..].iter().map(|e| e[k].as_f64().unwrap()).collect::<Vec<f64>>();
    println!(
        "decode taking the file -> pose written: p50 {:.0} ms, p99 {:.0} ms; stage times p50: decode {:.1}, cnn {:.1}, lstm {:.1} ms",
        pct(&seen, 0.5),
        pct(&seen, 0.99),
        pct(&col("decode_ms"), 0.5),
        pct(&col("cnn_ms"), 0.5),
        pct(&col("lstm_ms"), 0.5)
    );
    println!(
        "file appeared -> pose written: p50 {:.0} ms, p99 {:.0} ms, max {:.0} ms; {within} of {} within 200 ms; LSTM batch p50 {:.0}",
        pct(&lat, 0.5),
        pct(&lat, 0.99),
        pct(&lat, 1.0),
        lat.len(),
        pct(
            &ev[1..]
                .iter()
                .map(|e| e["lstm_batch"].as_f64().unwrap())
                .collect::<Vec<_>>(),
            0.5
        )
    );
}

fn main() {
    let a: Vec<usize> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (w, h, hidden, n, threads) = (
        *a.first().unwrap_or(&608),
        *a.get(1).unwrap_or(&184),
        *a.get(2).unwrap_or(&1000),
        *a.get(3).unwrap_or(&100),
        *a.get(4).unwrap_or(&2),
    );
    common::daemon_exe();
    common::print_cpu();
    let d = tempfile::tempdir().unwrap();
    let cfg = ModelConfig::new(Preset::Paper, h, w, hidden);
    let mdir = d.path().join("model");
    ModelDir::write(&mdir, &cfg, &DeepVo::init_tensors(&cfg, 1, false), StoreAs::F32).unwrap();
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let drive = Drive::generate(SynthConfig {
        width: 640,
        height: 192,
        frames: n,
        seed: 3,
    })
    .unwrap();
    let mut buf = Vec::new();
    for k in 0..n {
        drive.write_png(k, &cam.join(frame_name(k)), &mut buf).unwrap();
    }
    println!("{n} frames 640x192 PNG -> model {w}x{h}, hidden {hidden}, {threads} threads per compute stage");
    let (rec, alone) = stages_alone(&mdir, &cam, n, threads);
    println!("stage alone      p50 ms   p99 ms   frames/s");
    for (name, t) in &alone {
        println!(
            "  {name:<12} {:9.2} {:8.2} {:10.2}",
            pct(t, 0.5),
            pct(t, 0.99),
            1e3 / pct(t, 0.5)
        );
    }
    // `VO_BENCH_LSTM=f16` runs the pipeline with that implementation only.
    let only = std::env::var("VO_BENCH_LSTM").ok();
    let impls: Vec<LstmImpl> = LstmImpl::ALL
        .iter()
        .copied()
        .filter(|i| only.as_deref().is_none_or(|o| o == i.name()))
        .collect();
    for imp in &impls {
        // The slowest of decode, the CNN and this LSTM (with the CNN's time `cnn`).
        let slowest_with = |cnn: Option<f64>| {
            alone
                .iter()
                .filter(|(name, _)| !name.starts_with("lstm") || *name == format!("lstm {imp}"))
                .map(|(name, t)| match cnn {
                    Some(c) if name.starts_with("cnn") => c,
                    _ => pct(t, 0.5),
                })
                .fold(0.0, f64::max)
        };
        let slowest = slowest_with(None);
        let e2e = backlog(&cam, &mdir, d.path(), n, threads, *imp, slowest);
        // The CNN alone again right after, and the ratio against the mean of the runs before
        // and after.
        let again = pct(&rec.cnn_alone(threads).1, 0.5);
        let around = 2e3 / (slowest + slowest_with(Some(again)));
        println!(
            "CNN alone again right after: {:.2} frames/s; end to end against the slowest stage alone before and after (mean): {:.0} %",
            1e3 / again,
            100.0 * e2e / around
        );
    }
    for imp in &impls {
        live(&cam, &mdir, d.path(), n, threads, *imp, 10.0);
    }
}
