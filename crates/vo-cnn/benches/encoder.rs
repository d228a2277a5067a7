//! Encoder time per frame pair with random weights, `reference` and `fast` in the same run:
//! `cargo bench -p vo-cnn --bench encoder -- [WIDTH HEIGHT] [THREADS...]`. Prints ms per pair,
//! the per-layer table (ms and effective GFLOP/s = direct-convolution FLOPs / time) and the
//! largest relative difference of the two features. The onnxruntime peer runs in
//! `tools/bench/engine_vs_ort.sh`.

use std::time::Instant;
use vo_cnn::kernels::bf16::Bf16Kernel;
use vo_cnn::{Encoder, FastEncoder, Pair, PairEncoder, ReferenceEncoder, flops};
use vo_io::rng::SplitMix64;
use vo_io::tensors::{Tensor, TensorMap};

fn encoder(h: usize, w: usize) -> Encoder {
    let cfg = vo_cnn::EncoderConfig::new(vo_cnn::ConvStyle::Biased, h, w);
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
    Encoder::from_tensors(&mut t, &cfg).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let w: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(608);
    let h: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(184);
    let threads: Vec<usize> = if args.len() > 2 {
        args[2..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![1, 2]
    };
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l[13..].trim().to_owned())
        })
        .unwrap_or_default();
    let enc = encoder(h, w);
    let mut fast = FastEncoder::new(&enc);
    println!("{cpu}; fast kernels: {}", fast.isa().name());
    let mut rng = SplitMix64::new(2);
    let input: Vec<f32> = (0..enc.input_len()).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    // `VO_BENCH_PROFILE=N`: only N runs of `fast` on the first thread count (for `perf`).
    if let Some(n) = std::env::var("VO_BENCH_PROFILE")
        .ok()
        .and_then(|n| n.parse::<usize>().ok())
    {
        let mut out = vec![0.0; fast.feature_len()];
        for _ in 0..n {
            fast.encode(Pair::stacked(&input), &mut out, threads[0]).unwrap();
        }
        return;
    }
    if std::env::var_os("VO_BENCH_APART").is_some() {
        pairs_apart(&enc, Pair::stacked(&input), 20);
    }
    let mut reference = ReferenceEncoder::new(enc);
    let shapes = reference.encoder().shapes();
    let mut layer_flops = Vec::new();
    let mut cin = 6;
    for (spec, (c, oh, ow)) in vo_cnn::TABLE_I.iter().zip(&shapes) {
        layer_flops.push(2.0 * (cin * spec.kernel * spec.kernel * c * oh * ow) as f64);
        cin = *c;
    }
    for &th in &threads {
        table(
            &mut reference,
            &mut fast,
            Pair::stacked(&input),
            &layer_flops,
            (w, h, th),
        );
        for kernel in [Bf16Kernel::Avx512Bf16, Bf16Kernel::Amx] {
            bf16_line(
                reference.encoder(),
                &mut fast,
                Pair::stacked(&input),
                &layer_flops,
                (w, h, th),
                kernel,
            );
        }
    }
}

/// A bf16 encoder (`kernel`, where the CPU has it: the portable kernels are numerics
/// oracles, 60x slower, not contenders) against `fast`, alternated, medians; its per-layer
/// table (each layer's time from the previous layer's output to its own).
fn bf16_line(
    enc: &vo_cnn::Encoder,
    fast: &mut FastEncoder,
    input: Pair<'_>,
    layer_flops: &[f64],
    (w, h, th): (usize, usize, usize),
    kernel: Bf16Kernel,
) {
    let mut b = match vo_cnn::Bf16Encoder::new(enc, kernel) {
        Ok(b) => b,
        Err(e) => return println!("bf16 {kernel:?}: {e}"),
    };
    let mut out = vec![0.0; fast.feature_len()];
    let (mut tb, mut tf) = (Vec::new(), Vec::new());
    let mut per = vec![Vec::new(); layer_flops.len()];
    for rep in 0..12 {
        let t0 = Instant::now();
        let mut last = t0;
        b.encode_each(input, &mut out, th, |l, _| {
            if rep >= 2 {
                per[l].push(last.elapsed().as_secs_f64() * 1e3);
            }
            last = Instant::now();
        })
        .unwrap();
        let t1 = Instant::now();
        fast.encode(input, &mut out, th).unwrap();
        if rep >= 2 {
            tb.push(t1.duration_since(t0).as_secs_f64() * 1e3);
            tf.push(t1.elapsed().as_secs_f64() * 1e3);
        }
    }
    println!("{w}x{h}, {th} thread(s), bf16 {kernel:?}: layer      ms  GFLOP/s");
    for (i, spec) in vo_cnn::TABLE_I.iter().enumerate() {
        let t = median(per[i].clone());
        println!("  {:>8}  {t:>9.2} {:>8.1}", spec.name, layer_flops[i] / t / 1e6);
    }
    let (b, f) = (median(tb), median(tf));
    println!(
        "encoder {w}x{h} threads {th}: bf16 {kernel:?} {b:.2} ms, fast {f:.2} ms, bf16/fast {:.2}",
        b / f
    );
}

/// One thread count: per-layer medians of both encoders, then the totals and their difference.
fn table(
    reference: &mut ReferenceEncoder,
    fast: &mut FastEncoder,
    input: Pair<'_>,
    layer_flops: &[f64],
    (w, h, th): (usize, usize, usize),
) {
    let gf = flops(h, w) / 1e9;
    let (mut out_r, mut out_f) = (vec![0.0; reference.feature_len()], vec![0.0; reference.feature_len()]);
    let mut per = vec![[Vec::new(), Vec::new()]; 9];
    let mut totals = [Vec::new(), Vec::new()];
    for rep in 0..12 {
        let t0 = Instant::now();
        reference.encode(input, &mut out_r, th).unwrap();
        let tr = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        fast.encode_each(input, &mut out_f, th, |i, s, _| per[i][1].push(s))
            .unwrap();
        let tf = t0.elapsed().as_secs_f64();
        if rep >= 2 {
            totals[0].push(tr * 1e3);
            totals[1].push(tf * 1e3);
        }
    }
    for (i, t) in reference
        .encoder()
        .forward_timed(input, &mut out_r, &mut reference_scratch(reference), th)
        .unwrap()
        .iter()
        .enumerate()
    {
        per[i][0].push(t.as_secs_f64());
    }
    println!("{w}x{h}, {th} thread(s): layer      reference ms  GFLOP/s      fast ms  GFLOP/s");
    for (i, spec) in vo_cnn::TABLE_I.iter().enumerate() {
        let (r, f) = (median(per[i][0].clone()) * 1e3, median(per[i][1].clone()) * 1e3);
        println!(
            "  {:>8}  {r:>12.2} {:>8.1} {f:>12.2} {:>8.1}",
            spec.name,
            layer_flops[i] / r / 1e6,
            layer_flops[i] / f / 1e6
        );
    }
    let (r, f) = (median(totals[0].clone()), median(totals[1].clone()));
    let scale = out_r.iter().map(|v| v.abs()).fold(0.0f32, f32::max) as f64;
    let diff = out_r
        .iter()
        .zip(&out_f)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max) as f64;
    println!(
        "encoder {w}x{h} threads {th}: reference {r:.2} ms ({:.0} GFLOP/s), fast {f:.2} ms ({:.0} effective GFLOP/s), fast/reference {:.2}, max|fast-ref|/max|ref| {:.1e}",
        gf / r * 1e3,
        gf / f * 1e3,
        f / r,
        diff / scale
    );
}

/// Throughput of `fast` with two pairs in flight, one thread each (two encoders), against one
/// pair at a time on two threads, alternated: whether the cores are better used apart.
fn pairs_apart(enc: &Encoder, input: Pair<'_>, pairs: usize) {
    let mut encs = [FastEncoder::new(enc), FastEncoder::new(enc)];
    let mut feats = vec![vec![0.0; encs[0].feature_len()]; 2];
    let (mut together, mut apart) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        let t0 = Instant::now();
        for _ in 0..pairs {
            encs[0].encode(input, &mut feats[0], 2).unwrap();
        }
        together.push(t0.elapsed().as_secs_f64() * 1e3 / pairs as f64);
        let t0 = Instant::now();
        std::thread::scope(|s| {
            for (e, f) in encs.iter_mut().zip(feats.iter_mut()) {
                s.spawn(move || {
                    for _ in 0..pairs / 2 {
                        e.encode(input, f, 1).unwrap();
                    }
                });
            }
        });
        apart.push(t0.elapsed().as_secs_f64() * 1e3 / pairs as f64);
    }
    let forked = [
        std::sync::Mutex::new(encs[0].fork_fast()),
        std::sync::Mutex::new(encs[0].fork_fast()),
    ];
    let mut shared = Vec::new();
    let per_layer = std::sync::Mutex::new(vec![Vec::new(); 9]);
    for _ in 0..3 {
        let t0 = Instant::now();
        vo_threads::run(2, &|t| {
            let mut f = vec![0.0; encs[0].feature_len()];
            let mut e = forked[t].lock().unwrap();
            let mut mine = vec![Vec::new(); 9];
            for _ in 0..pairs / 2 {
                e.encode_each(input, &mut f, 1, |i, s, _| mine[i].push(s * 1e3))
                    .unwrap();
            }
            let mut all = per_layer.lock().unwrap();
            all.iter_mut().zip(mine).for_each(|(a, m)| a.extend(m));
        });
        shared.push(t0.elapsed().as_secs_f64() * 1e3 / pairs as f64);
    }
    let per_layer = per_layer.into_inner().unwrap();
    let layers: Vec<String> = vo_cnn::TABLE_I
        .iter()
        .zip(per_layer)
        .map(|(spec, v)| format!("{} {:.2}", spec.name, median(v)))
        .collect();
    println!(
        "per layer, ms on one thread while the other encodes too: {}",
        layers.join(", ")
    );
    println!(
        "two pairs at once as the CNN stage and vo-infer run them (forked encoders sharing the weights, vo_threads): {:.2} ms per pair",
        median(shared)
    );
    println!(
        "fast, {pairs} pairs x 3: one pair at a time on 2 threads {:.2} ms per pair (median); two pairs at once, 1 thread each, {:.2} ms per pair",
        median(together),
        median(apart)
    );
}

fn reference_scratch(r: &ReferenceEncoder) -> vo_cnn::EncoderScratch {
    r.encoder().scratch()
}
