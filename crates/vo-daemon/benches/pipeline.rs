//! Per-stage and end-to-end throughput: each stage alone on recorded inputs, then the whole
//! pipeline (real processes) on the same frames, end-to-end frames/s against the slowest stage.
//! `cargo build --release -p vo-daemon && cargo bench -p vo-daemon --bench pipeline --
//! [WIDTH HEIGHT HIDDEN FRAMES THREADS]` (default 608 184 1000 100 2).

mod common;

use std::time::Instant;
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig, frame_name};

fn pct(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    s[((s.len() - 1) as f64 * q).round() as usize]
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

    // Each stage alone, on recorded inputs.
    let m = DeepVo::load(&mdir).unwrap();
    let mut dec = m.decoder().unwrap();
    let fl = m.frame_size().unwrap().frame_len();
    let mut frames = vec![0.0f32; n * fl];
    let mut t_dec = Vec::new();
    for k in 0..n {
        let t0 = Instant::now();
        dec.decode_file(&cam.join(frame_name(k)), &mut frames[k * fl..(k + 1) * fl])
            .unwrap();
        t_dec.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let mut scratch = m.encoder.scratch();
    let mut pair = vec![0.0f32; 2 * fl];
    let mut feats = vec![0.0f32; (n - 1) * m.encoder.feature_len()];
    let fe = m.encoder.feature_len();
    let mut t_cnn = Vec::new();
    for k in 1..n {
        pair[..fl].copy_from_slice(&frames[(k - 1) * fl..k * fl]);
        pair[fl..].copy_from_slice(&frames[k * fl..(k + 1) * fl]);
        let t0 = Instant::now();
        m.encoder
            .forward(&pair, &mut feats[(k - 1) * fe..k * fe], &mut scratch, threads)
            .unwrap();
        t_cnn.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let mut st = m.lstm.zero_state();
    let mut t_lstm = Vec::new();
    for k in 0..n - 1 {
        let t0 = Instant::now();
        m.lstm.step(&feats[k * fe..(k + 1) * fe], &mut st, threads).unwrap();
        t_lstm.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    drop(m);
    let alone = [("decode", &t_dec), ("cnn", &t_cnn), ("lstm", &t_lstm)];
    println!("stage alone      p50 ms   p99 ms   frames/s");
    for (name, t) in alone {
        println!(
            "  {name:<8} {:9.2} {:8.2} {:10.2}",
            pct(t, 0.5),
            pct(t, 0.99),
            1e3 / pct(t, 0.5)
        );
    }
    let slowest = alone.iter().map(|(_, t)| pct(t, 0.5)).fold(0.0, f64::max);

    // The pipeline on the same frames (a backlog: throughput, not camera pacing), with the
    // LSTM stage on two threads and on one.
    for lstm_impl in ["f32"] {
        println!("--- pipeline, LSTM stage on {lstm_impl}");
        let out = d.path().join(format!("traj-{lstm_impl}.txt"));
        let t0 = Instant::now();
        let st = common::run_command(&cam, &mdir, &out, 3, threads)
            .args(["--lstm-impl", lstm_impl])
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let wall = t0.elapsed().as_secs_f64();
        let ev: Vec<serde_json::Value> = vo_daemon::records::read_events(&out.with_extension("events.jsonl"))
            .unwrap()
            .iter()
            .map(|e| serde_json::to_value(e.pose().unwrap()).unwrap())
            .collect();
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
        // Steady state: from the first pose written after frame 0 to the last. The LSTM
        // writes a batch of poses at once (each fsynced, so a burst spans a few ms), so the
        // frames of that first burst do not count.
        let written = col("written_ns");
        let first_burst = written.iter().filter(|t| **t - written[0] < 50e6).count();
        let span = (written[written.len() - 1] - written[0]) * 1e-9;
        let e2e = (written.len() - first_burst) as f64 / span;
        let batches = col("lstm_batch");
        println!(
            "end to end: {e2e:.2} frames/s (steady state, frames {}..{n}); slowest stage alone {:.2} frames/s; ratio {:.0} %; LSTM batch p50 {:.0}",
            first_burst + 1,
            1e3 / slowest,
            100.0 * e2e / (1e3 / slowest),
            pct(&batches, 0.5)
        );
        // The whole backlog, fill and drain included: first file taken to last pose written.
        let taken = ev[0]["written_ns"].as_f64().unwrap() - ev[0]["latency_ms"].as_f64().unwrap() * 1e6;
        let whole = (n - 1) as f64 / ((written[written.len() - 1] - taken) * 1e-9);
        println!(
            "whole backlog: {whole:.2} frames/s ({:.0} % of the slowest stage alone)",
            100.0 * whole / (1e3 / slowest)
        );
        let lat = col("latency_ms");
        println!(
            "file seen -> pose written (backlog, so includes queueing): p50 {:.0} ms, p99 {:.0} ms; daemon wall {wall:.1} s incl. start and idle exit",
            pct(&lat, 0.5),
            pct(&lat, 0.99)
        );
        println!(
            "10 Hz at {w}x{h} on this machine: {}",
            if e2e >= 10.0 { "yes" } else { "no" }
        );
    }
}
