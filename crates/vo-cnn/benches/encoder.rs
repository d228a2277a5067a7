//! Encoder time per frame pair with random weights: `cargo bench -p vo-cnn --bench encoder --
//! [WIDTH HEIGHT] [THREADS...]`. Prints ms and the fraction of the 2-core FMA peak used.
//! The onnxruntime peer runs in `tools/bench/engine_vs_ort.sh`, which calls this.

use std::time::Instant;
use vo_cnn::{Encoder, flops};
use vo_io::model::{ModelConfig, Preset};
use vo_io::rng::SplitMix64;
use vo_io::tensors::{Tensor, TensorMap};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let w: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(608);
    let h: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(184);
    let threads: Vec<usize> = if args.len() > 2 {
        args[2..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![1, 2]
    };
    let cfg = ModelConfig {
        preset: Preset::Paper,
        height: h,
        width: w,
        hidden: 8,
        layers: 2,
        mean: [0.0; 3],
        std: [1.0; 3],
        bn_eps: 1e-5,
        leaky_slope: 0.1,
        channels: None,
        notes: Default::default(),
    };
    let mut rng = SplitMix64::new(1);
    let mut t = TensorMap::new("random");
    let mut cin = 6;
    for spec in vo_cnn::TABLE_I {
        let n = &spec.name[4..];
        let fan = cin * spec.kernel * spec.kernel;
        let wv: Vec<f32> = (0..spec.out_channels * fan)
            .map(|_| rng.range(-1.0, 1.0) as f32 * (3.0 / fan as f64).sqrt() as f32)
            .collect();
        t.insert(
            format!("conv{n}.0.weight"),
            Tensor::new(vec![spec.out_channels, cin, spec.kernel, spec.kernel], wv),
        );
        t.insert(
            format!("conv{n}.0.bias"),
            Tensor::new(vec![spec.out_channels], vec![0.01; spec.out_channels]),
        );
        cin = spec.out_channels;
    }
    let enc = Encoder::from_tensors(&mut t, &cfg).unwrap();
    let input: Vec<f32> = (0..enc.input_len()).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let mut out = vec![0.0; enc.feature_len()];
    let gf = flops(h, w) / 1e9;
    for &th in &threads {
        let mut scratch = enc.scratch();
        for _ in 0..2 {
            enc.forward(&input, &mut out, &mut scratch, th).unwrap();
        }
        let mut times = Vec::new();
        for _ in 0..10 {
            let t0 = Instant::now();
            enc.forward(&input, &mut out, &mut scratch, th).unwrap();
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let med = times[times.len() / 2];
        let per = enc.forward_timed(&input, &mut out, &mut scratch, th).unwrap();
        let shapes = vo_cnn::layer_shapes(h, w);
        let mut cin = 6;
        let (mut ih, mut iw) = (h, w);
        for ((spec, d), (c, oh, ow)) in vo_cnn::TABLE_I.iter().zip(&per).zip(&shapes) {
            let f = 2.0 * (cin * spec.kernel * spec.kernel * c * oh * ow) as f64;
            let ms = d.as_secs_f64() * 1e3;
            println!(
                "  {:>8} {cin:>4}x{ih}x{iw} -> {c}x{oh}x{ow}: {ms:7.2} ms {:6.1} GFLOP/s",
                spec.name,
                f / ms / 1e6
            );
            (cin, ih, iw) = (*c, *oh, *ow);
        }
        println!(
            "ours encoder {w}x{h} threads {th}: median {med:.2} ms (min {:.2}), {:.1} GFLOP/s, {:.0} % of {} GFLOP/s FMA peak",
            times[0],
            gf / med * 1e3,
            100.0 * gf / med * 1e3 / (200.0 * th as f64),
            200 * th
        );
    }
}
