//! LSTM step time: `cargo bench -p vo-lstm --bench lstm_step -- [INPUT HIDDEN] [THREADS...]`.
//! Prints ms per step and the weight bandwidth it implies.

use std::time::Instant;
use vo_io::rng::SplitMix64;
use vo_io::tensors::TensorMap;
use vo_lstm::PoseLstm;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let input: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(30720);
    let hidden: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let threads: Vec<usize> = if args.len() > 2 {
        args[2..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![1, 2]
    };
    let mut t = TensorMap::new("random");
    PoseLstm::init_tensors(&mut t, input, hidden, 2, &mut SplitMix64::new(1));
    let m = PoseLstm::from_tensors(&mut t, input, hidden, 2).unwrap();
    let bytes = 4.0
        * m.layers
            .iter()
            .map(|l| (l.w_ih.len() + l.w_hh.len()) as f64)
            .sum::<f64>();
    let x: Vec<f32> = (0..input).map(|i| (i as f32 * 0.01).sin()).collect();
    for &th in &threads {
        let mut st = m.zero_state();
        m.step(&x, &mut st, th).unwrap();
        let mut times = Vec::new();
        for _ in 0..10 {
            let t0 = Instant::now();
            m.step(&x, &mut st, th).unwrap();
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let med = times[times.len() / 2];
        println!(
            "ours lstm step in {input} hidden {hidden} threads {th}: median {med:.2} ms (min {:.2}), {:.1} GB/s of weights",
            times[0],
            bytes / med / 1e6
        );
        // Queued frames: the first layer's weights read once for a batch (the LSTM stage
        // does this when frames wait behind the one it has).
        for k in [2, 4] {
            let xs: Vec<f32> = (0..k).flat_map(|_| x.iter().copied()).collect();
            let mut times = Vec::new();
            for _ in 0..5 {
                let t0 = Instant::now();
                m.seq(&xs, k, &mut st, th).unwrap();
                times.push(t0.elapsed().as_secs_f64() * 1e3 / k as f64);
            }
            times.sort_by(|a, b| a.partial_cmp(b).unwrap());
            println!(
                "ours lstm batch of {k} threads {th}: median {:.2} ms per step ({:.2}x the single step)",
                times[2],
                times[2] / med
            );
        }
    }
}
