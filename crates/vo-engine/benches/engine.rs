//! Engine timings on a model directory: `cargo bench -p vo-daemon --bench engine -- MODEL_DIR
//! THREADS [REPS]`. Prints CNN ms per frame pair (+ share of the FMA ceiling) and LSTM ms per
//! step (+ weight GB/s). `tools/bench/engine_vs_ort.sh` runs onnxruntime on the same directory.

use std::path::PathBuf;
use std::time::Instant;
use vo_engine::DeepVo;

fn median(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    (v[v.len() / 2], v[0])
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let dir = PathBuf::from(args.first().expect("usage: engine MODEL_DIR THREADS [REPS]"));
    let threads: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    // FMA ceiling per core measured on this machine (GFLOP/s); override with VO_PEAK_GFLOPS.
    let peak: f64 = std::env::var("VO_PEAK_GFLOPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(45.0);
    let m = DeepVo::load(&dir).expect("model");
    let (h, w) = (m.config.height, m.config.width);
    let pair: Vec<f32> = (0..m.encoder.input_len())
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let mut feat = vec![0.0; m.encoder.feature_len()];
    let mut scratch = m.encoder.scratch();
    for _ in 0..2 {
        m.encoder.forward(&pair, &mut feat, &mut scratch, threads).unwrap();
    }
    let (med, min) = median(
        (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                m.encoder.forward(&pair, &mut feat, &mut scratch, threads).unwrap();
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    );
    let gf = vo_cnn::flops(h, w) / 1e9;
    println!(
        "ours encoder {w}x{h} threads {threads}: median {med:.2} ms (min {min:.2}), {:.1} GFLOP/s = {:.0} % of {:.0} GFLOP/s ({peak} per core)",
        gf / med * 1e3,
        100.0 * gf / med * 1e3 / (peak * threads as f64),
        peak * threads as f64
    );
    let mut st = m.lstm.zero_state();
    m.lstm.step(&feat, &mut st, threads).unwrap();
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
                m.lstm.step(&feat, &mut st, threads).unwrap();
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
