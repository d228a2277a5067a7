//! Engine timings on a model directory, every CNN implementation in the same run:
//! `cargo bench -p vo-engine --bench engine -- MODEL_DIR THREADS [REPS]`. Prints, per CNN
//! implementation, ms per frame pair (median of REPS, the implementations interleaved) and
//! the LSTM step (ms + weight GB/s). `tools/bench/engine_vs_ort.sh` runs onnxruntime on the
//! same directory.

use std::path::PathBuf;
use std::time::Instant;
use vo_engine::{CnnImpl, DeepVo};

fn median(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0])
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let dir = PathBuf::from(args.first().expect("usage: engine MODEL_DIR THREADS [REPS]"));
    let threads: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let m = DeepVo::load(&dir).expect("model");
    let (h, w) = (m.config.height, m.config.width);
    let pair: Vec<f32> = (0..m.encoder.input_len())
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let mut cnns: Vec<_> = CnnImpl::ALL
        .iter()
        .filter(|i| i.available())
        .map(|i| (*i, i.build(m.encoder.clone()).unwrap()))
        .collect();
    let mut feats = vec![vec![0.0; m.encoder.feature_len()]; cnns.len()];
    let mut times = vec![Vec::new(); cnns.len()];
    for rep in 0..reps + 2 {
        for ((_, cnn), (f, t)) in cnns.iter_mut().zip(feats.iter_mut().zip(times.iter_mut())) {
            let t0 = Instant::now();
            cnn.encode(vo_engine::Pair::stacked(&pair), f, threads).unwrap();
            if rep >= 2 {
                t.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let gf = vo_cnn::flops(h, w) / 1e9;
    let scale = feats[0].iter().fold(0.0f32, |a, v| a.max(v.abs()));
    for ((imp, _), (f, t)) in cnns.iter().zip(feats.iter().zip(times)) {
        let (med, min) = median(t);
        let diff = f.iter().zip(&feats[0]).fold(0.0f32, |a, (x, y)| a.max((x - y).abs()));
        println!(
            "ours encoder {imp} {w}x{h} threads {threads}: median {med:.2} ms (min {min:.2}), {:.1} effective GFLOP/s; max|f - reference| / max|reference| {:.1e}",
            gf / med * 1e3,
            diff / scale
        );
    }
    let mut st = m.lstm.zero_state();
    m.lstm.step(&feats[0], &mut st, threads).unwrap();
    let bytes = 4.0
        * m.lstm
            .layers
            .iter()
            .map(|l| (l.w_ih.len() + l.w_hh.len()) as f64)
            .sum::<f64>();
    let (med, min) = median(
        (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                m.lstm.step(&feats[0], &mut st, threads).unwrap();
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    );
    println!(
        "ours lstm step in {} hidden {} threads {threads}: median {med:.2} ms (min {min:.2}), {:.1} GB/s of weights",
        m.encoder.feature_len(),
        m.config.hidden,
        bytes / med / 1e6
    );
}
