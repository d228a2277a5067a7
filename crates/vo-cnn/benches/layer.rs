//! One encoder layer at a time, every implementation that takes it, interleaved, median of
//! 30: `cargo bench -p vo-cnn --bench layer -- [WIDTH HEIGHT] [THREADS]`. For tuning.

use std::time::Instant;
use vo_cnn::conv::{Activation, Conv2d, ConvScratch};
use vo_cnn::fast::direct::{DirectConv, DirectScratch};
use vo_cnn::fast::layer::ConvLayer;
use vo_cnn::fast::phased::{PhasedConv, PhasedScratch};
use vo_cnn::fast::winograd::{WinogradConv, WinogradScratch};
use vo_cnn::kernels::Isa;
use vo_cnn::{ChwMut, ChwRef};
use vo_io::rng::SplitMix64;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let w: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(608);
    let h: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(184);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let isa = Isa::selected();
    let mut rng = SplitMix64::new(3);
    let shapes = vo_cnn::layer_shapes(h, w);
    let (mut ih, mut iw, mut cin) = (h, w, 6);
    println!(
        "{w}x{h}, {threads} thread(s), {}: layer  reference  direct  winograd  phased (ms)",
        isa.name()
    );
    for (spec, &(cout, oh, ow)) in vo_cnn::TABLE_I.iter().zip(&shapes) {
        let k = spec.kernel;
        let c = Conv2d {
            cin,
            cout,
            kernel: k,
            stride: spec.stride,
            padding: spec.padding,
            weight: (0..cout * cin * k * k).map(|_| rng.range(-0.1, 0.1) as f32).collect(),
            bias: vec![0.01; cout],
            activation: Activation::Relu,
        };
        let x: Vec<f32> = (0..cin * ih * iw).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let mut out = vec![0.0; cout * oh * ow];
        let input = ChwRef::new(&x, cin, ih, iw);
        let d = DirectConv::new(&c);
        let wg = WinogradConv::new(&c);
        let ph = PhasedConv::new(&c, isa);
        let (mut cs, mut ds, mut ws, mut ps) = (
            ConvScratch::default(),
            DirectScratch::default(),
            WinogradScratch::default(),
            PhasedScratch::default(),
        );
        let mut t = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
        for _ in 0..30 {
            let t0 = Instant::now();
            c.forward(input, &mut out, &mut cs, threads);
            t[0].push(t0.elapsed().as_secs_f64() * 1e3);
            let t0 = Instant::now();
            d.forward(isa, input, ChwMut::new(&mut out, cout, oh, ow), &mut ds, threads);
            t[1].push(t0.elapsed().as_secs_f64() * 1e3);
            if let Some(wg) = &wg {
                let t0 = Instant::now();
                wg.forward(isa, input, ChwMut::new(&mut out, cout, oh, ow), &mut ws, threads);
                t[2].push(t0.elapsed().as_secs_f64() * 1e3);
            }
            if let Some(ph) = &ph {
                let t0 = Instant::now();
                ph.forward(isa, input, ChwMut::new(&mut out, cout, oh, ow), &mut ps, threads);
                t[3].push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        let show = |v: &Vec<f64>| -> String {
            if v.is_empty() {
                return "-".into();
            }
            let min = v.iter().cloned().fold(f64::INFINITY, f64::min);
            format!("{:.2} (min {min:.2})", median(v.clone()))
        };
        println!(
            "  {:>8} {:>18} {:>18} {:>18} {:>18}",
            spec.name,
            show(&t[0]),
            show(&t[1]),
            show(&t[2]),
            show(&t[3])
        );
        (ih, iw, cin) = (oh, ow, cout);
    }
}
