//! Training throughput: `cargo bench -p vo-train --bench throughput -- [WIDTH HEIGHT HIDDEN
//! THREADS STEPS CHANNEL_DIV]` (default the paper model at 608 x 184, hidden 1000, 2 threads,
//! Table I's channels; the demo model is `192 64 64 2 20 4`). One batch of `THREADS`
//! sub-sequences of 5 frames (4 pairs) per optimiser step, random frames.

use std::time::Instant;
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::Preset;
use vo_io::rng::SplitMix64;
use vo_train::data::Sample;
use vo_train::net::TrainNet;
use vo_train::optim::{Kind, Optimizer};
use vo_train::trainer;

fn main() {
    let a: Vec<usize> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (w, h, hidden, threads, steps) = (
        *a.first().unwrap_or(&608),
        *a.get(1).unwrap_or(&184),
        *a.get(2).unwrap_or(&1000),
        *a.get(3).unwrap_or(&2),
        *a.get(4).unwrap_or(&2),
    );
    let div = *a.get(5).unwrap_or(&1);
    let mut cfg = ModelConfig::new(Preset::Paper, h, w, hidden);
    let channels = vo_cnn::TABLE_I_CHANNELS.map(|c| c / div);
    cfg.channels = (div > 1).then_some(channels);
    let mut t = DeepVo::init_tensors(&cfg, 1, false);
    let m = DeepVo::from_tensors(cfg, &mut t).unwrap();
    let feat = m.encoder.feature_len();
    let mut net = TrainNet::new(m.encoder, m.lstm, 100.0, 0.5);
    let shapes: Vec<usize> = net.params().iter().map(|(_, _, p)| p.len()).collect();
    let mut opt = Optimizer::new(Kind::Adagrad, 1e-3, &shapes);
    let mut rng = SplitMix64::new(3);
    let frames: Vec<Vec<f32>> = (0..5 * threads)
        .map(|_| (0..3 * w * h).map(|_| rng.range(-1.0, 1.0) as f32).collect())
        .collect();
    let samples: Vec<Sample<'_>> = (0..threads)
        .map(|i| Sample {
            frames: frames[5 * i..5 * i + 5].iter().map(|f| f.as_slice()).collect(),
            targets: vec![[0.01, 0.02, 0.0, 0.0, 0.0, 1.0]; 4],
        })
        .collect();
    let batch: Vec<&Sample<'_>> = samples.iter().collect();
    let mut carries = vec![net.zero_carry(); batch.len()];
    trainer::step(&mut net, &mut opt, &batch, &mut carries, threads, &mut rng);
    let t0 = Instant::now();
    for _ in 0..steps {
        trainer::step(&mut net, &mut opt, &batch, &mut carries, threads, &mut rng);
    }
    let secs = t0.elapsed().as_secs_f64() / steps as f64;
    let pairs = 4.0 * threads as f64;
    // Forward + backward ≈ 3x the forward FLOPs for the CNN and the LSTM input projection.
    let lstm = 2.0 * 4.0 * hidden as f64 * (feat + 3 * hidden) as f64;
    let gflop = pairs * 3.0 * (vo_cnn::flops_with(h, w, &channels) + lstm) / 1e9;
    println!(
        "train {w}x{h} channels / {div}, hidden {hidden}, {threads} threads: {:.2} s per step of {threads} sub-sequences ({:.2} samples/s, {:.2} frame pairs/s), {:.1} GFLOP/s",
        secs,
        threads as f64 / secs,
        pairs / secs,
        gflop / secs
    );
}
