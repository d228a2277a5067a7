//! `bf16`: every layer as one bf16 GEMM ([`crate::kernels::bf16`]) over its input's channel
//! pairs (`planes.rs`): the weights rounded to bf16 once at load, each layer's input rounded
//! once into its pair planes, f32 sums over k in tap-major order, bias and activation in
//! f32. Tiles of `TN` output pixels are handed to threads from a counter; a tile is
//! computed the same way by any thread, so the bits do not depend on the schedule, and the
//! kernels give one another's bits, so neither on the CPU's bf16 instructions.

mod planes;

use crate::chw::ChwRef;
use crate::conv::{Conv2d, epilogue};
use crate::kernels::bf16::{Bf16Kernel, PackedA16, PairsB};
use crate::{Encoder, Error, Pair, PairEncoder, Result};
use planes::Geometry;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Output pixels per tile (the GEMM's columns: 4 vectors of 16).
const TN: usize = 64;

struct Layer {
    conv: Conv2d,
    /// The weights, tap-major ([`planes::tap_major`]).
    a: PackedA16,
    /// The input's size, where its pairs lie, and each pair row's offset: fixed at load.
    input: (usize, usize),
    g: Geometry,
    rows_at: Vec<usize>,
}

pub struct Bf16Encoder {
    layers: Arc<Vec<Layer>>,
    height: usize,
    width: usize,
    /// Each layer's output (C, H, W), the encoder's own.
    shapes: Arc<Vec<(usize, usize, usize)>>,
    kernel: Bf16Kernel,
    acts: [Vec<f32>; 2],
    /// The layer's input pairs, and each thread's tile of outputs.
    planes: Vec<u32>,
    tiles: Vec<Vec<f32>>,
}

impl Bf16Encoder {
    pub const NAME: &'static str = "bf16";

    /// The encoder's weights in bf16, computed with `kernel`; refused where the CPU lacks it.
    pub fn new(encoder: &Encoder, kernel: Bf16Kernel) -> Result<Self> {
        if let Some(feature) = kernel.missing() {
            return Err(Error::Unsupported {
                what: "the bf16 CNN",
                feature,
            });
        }
        let mut input = (encoder.height, encoder.width);
        let layers = encoder
            .layers
            .iter()
            .map(|c| {
                let g = Geometry::new(c, input);
                let layer = Layer {
                    a: PackedA16::new(
                        &planes::tap_major(c),
                        c.cout,
                        c.kernel * c.kernel * c.cin.div_ceil(2) * 2,
                    ),
                    conv: c.clone(),
                    input,
                    g,
                    rows_at: g.rows(c.kernel),
                };
                input = (g.oh, g.ow);
                layer
            })
            .collect();
        Ok(Self {
            layers: Arc::new(layers),
            height: encoder.height,
            width: encoder.width,
            shapes: Arc::new(encoder.shapes()),
            kernel,
            acts: [Vec::new(), Vec::new()],
            planes: Vec::new(),
            tiles: Vec::new(),
        })
    }

    /// Layer `l` into `out`, on `threads` threads: the input's pair planes,
    /// then work items of a tile of [`TN`] columns and a part of the output channels (one
    /// part, unless there are fewer tiles than threads, as in conv6).
    fn layer(&mut self, l: usize, x: ChwRef<'_>, out: &mut [f32], threads: usize) {
        let layer = &self.layers[l];
        let (conv, g) = (&layer.conv, layer.g);
        self.planes.resize(g.len(), 0);
        planes::fill(self.kernel, x, conv.padding, g, &mut self.planes, threads);
        let rows_at = &layer.rows_at;
        let (n, cols) = (g.oh * g.ow, g.columns());
        let tiles = cols.div_ceil(TN);
        let parts = threads.div_ceil(tiles).clamp(1, conv.cout.div_ceil(4));
        let part_rows = conv.cout.div_ceil(parts).next_multiple_of(4);
        let items = tiles * parts;
        let threads = threads.clamp(1, items);
        self.tiles.resize_with(threads.max(self.tiles.len()), Vec::new);
        let (next, o, kernel) = (AtomicUsize::new(0), vo_threads::Disjoint::new(out), self.kernel);
        let (o, pairs) = (&o, &self.planes[..]);
        let tiles_of = vo_threads::Disjoint::new(&mut self.tiles[..threads]);
        vo_threads::run(threads, &|t| {
            // SAFETY: tile buffer t is thread t's alone.
            let c = unsafe { tiles_of.item_mut(t) };
            loop {
                let item = next.fetch_add(1, Ordering::Relaxed);
                if item >= items {
                    break;
                }
                let (ti, part) = (item / parts, item % parts);
                let (q0, q1) = (ti * TN, ((ti + 1) * TN).min(cols));
                let rows = (part * part_rows).min(conv.cout)..((part + 1) * part_rows).min(conv.cout);
                let tn = q1 - q0;
                c.resize(rows.len() * tn, 0.0);
                kernel.gemm_rows(&layer.a, rows.clone(), PairsB::new(pairs, rows_at, q0, tn), c);
                for (co, row) in rows.zip(c.chunks_exact_mut(tn)) {
                    for (at, seg) in kept_runs(g, q0, row) {
                        epilogue(seg, conv.bias[co], conv.activation);
                        // SAFETY: output pixels of columns q0..q1 are this item's alone.
                        unsafe { o.slice_mut(co * n + at, seg.len()) }.copy_from_slice(seg);
                    }
                }
            }
        });
    }

    /// [`PairEncoder::encode`], calling `each(layer, output)` after every layer (the
    /// per-layer error against f32).
    pub fn encode_each(
        &mut self,
        pair: Pair<'_>,
        feature: &mut [f32],
        threads: usize,
        mut each: impl FnMut(usize, &[f32]),
    ) -> Result<()> {
        let shapes = self.shapes.clone();
        let (c, fh, fw) = *shapes.last().expect("layers");
        crate::encoder::check_lengths(pair.len(), self.input_len(), feature.len(), c * fh * fw)?;
        let max = shapes.iter().map(|(c, h, w)| c * h * w).max().unwrap_or(0);
        let mut acts = std::mem::take(&mut self.acts);
        acts.iter_mut().for_each(|a| a.resize(max, 0.0));
        let last = shapes.len() - 1;
        for (l, &(c, oh, ow)) in shapes.iter().enumerate() {
            let [a, b] = &mut acts;
            let ((h, w), cin) = (self.layers[l].input, self.layers[l].conv.cin);
            let (x, dst): (ChwRef<'_>, &mut [f32]) = match (l, l % 2) {
                (0, _) => (pair.chw(h, w), &mut a[..c * oh * ow]),
                (_, 1) => (ChwRef::new(&a[..cin * h * w], cin, h, w), &mut b[..c * oh * ow]),
                _ => (ChwRef::new(&b[..cin * h * w], cin, h, w), &mut a[..c * oh * ow]),
            };
            if l == last {
                self.layer(l, x, feature, threads);
                each(l, feature);
            } else {
                self.layer(l, x, dst, threads);
                each(l, dst);
            }
        }
        self.acts = acts;
        Ok(())
    }
}

/// The runs of `row` (one output channel's columns `q0 ..` of the planes' grid) that are
/// output pixels, each with its index in the `oh x ow` output plane (the grid's columns past
/// `ow` are dropped).
fn kept_runs(g: Geometry, q0: usize, row: &mut [f32]) -> impl Iterator<Item = (usize, &mut [f32])> {
    let mut rest = row;
    let mut q = q0;
    std::iter::from_fn(move || {
        while !rest.is_empty() {
            let (oy, ox) = (q / g.wph, q % g.wph);
            let run = (g.wph - ox).min(rest.len());
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(run);
            rest = tail;
            q += run;
            let kept = run.min(g.ow.saturating_sub(ox));
            if kept > 0 {
                return Some((oy * g.ow + ox, &mut head[..kept]));
            }
        }
        None
    })
}

impl PairEncoder for Bf16Encoder {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn input_len(&self) -> usize {
        6 * self.height * self.width
    }

    fn feature_shape(&self) -> (usize, usize, usize) {
        *self.shapes.last().expect("layers")
    }

    fn encode(&mut self, pair: Pair<'_>, feature: &mut [f32], threads: usize) -> Result<()> {
        self.encode_each(pair, feature, threads, |_, _| {})
    }

    fn fork(&self) -> Box<dyn PairEncoder> {
        Box::new(Self {
            layers: self.layers.clone(),
            height: self.height,
            width: self.width,
            shapes: self.shapes.clone(),
            kernel: self.kernel,
            acts: [Vec::new(), Vec::new()],
            planes: Vec::new(),
            tiles: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ConvStyle, EncoderConfig, TABLE_I_CHANNELS};
    use vo_core::rng::SplitMix64;
    use vo_core::tensor::TensorMap;

    /// Table I at a quarter of its channels, random weights, and a random pair.
    fn small(h: usize, w: usize) -> (Encoder, Vec<f32>) {
        let mut cfg = EncoderConfig::new(ConvStyle::Biased, h, w);
        cfg.channels = TABLE_I_CHANNELS.map(|c| c / 4);
        let mut t = TensorMap::new("random");
        let mut rng = SplitMix64::new(11);
        Encoder::init_tensors(&mut t, cfg.style, &cfg.channels, &mut rng, false);
        let enc = Encoder::from_tensors(&mut t, &cfg).unwrap();
        let pair = (0..enc.input_len()).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        (enc, pair)
    }

    /// Columns q 2..9 of a grid 5 wide over a 2 x 3 output: q 2 is pixel (0, 2), q 5..8
    /// are (1, 0..3), q 3, 4 and 8 are past the output's width.
    #[test]
    fn the_kept_runs_are_the_output_pixels() {
        let g = planes::Geometry {
            s: 1,
            pairs: 1,
            hph: 4,
            wph: 5,
            oh: 2,
            ow: 3,
        };
        let mut row: Vec<f32> = (2..9).map(|q| q as f32).collect();
        let runs: Vec<(usize, Vec<f32>)> = kept_runs(g, 2, &mut row).map(|(at, r)| (at, r.to_vec())).collect();
        assert_eq!(runs, [(2, vec![2.0]), (3, vec![5.0, 6.0, 7.0])]);
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// `kernel`'s feature on 1 and on 2 threads, which are the same bits.
    fn feature(enc: &Encoder, pair: &[f32], kernel: Bf16Kernel) -> Vec<u32> {
        let mut r = Bf16Encoder::new(enc, kernel).unwrap();
        let (mut one, mut two) = (vec![0.0; r.feature_len()], vec![0.0; r.feature_len()]);
        r.encode(Pair::stacked(pair), &mut one, 1).unwrap();
        r.fork().encode(Pair::stacked(pair), &mut two, 2).unwrap();
        assert_eq!(bits(&one), bits(&two), "{kernel:?} on 1 and 2 threads");
        bits(&one)
    }

    #[test]
    fn the_same_bits_on_any_thread_count_and_kernel() {
        let (enc, pair) = small(64, 128);
        let (pairs, tiles) = (
            feature(&enc, &pair, Bf16Kernel::Reference),
            feature(&enc, &pair, Bf16Kernel::Tiles),
        );
        assert_ne!(pairs, tiles, "two sum orders");
        // The tiles' bits are asserted only under VO_AMX_BITS=1 until a CPU with AMX has shown
        // that they sum as the model does (kernels/bf16/tiled); else within bf16's error.
        let amx_bits = std::env::var_os("VO_AMX_BITS").is_some_and(|v| v == "1");
        for (kernel, want, exact) in [
            (Bf16Kernel::Avx512Bf16, &pairs, true),
            (Bf16Kernel::Amx, &tiles, amx_bits),
        ] {
            let Some(feature_name) = kernel.missing() else {
                let got = feature(&enc, &pair, kernel);
                let same = got.iter().zip(want).filter(|(a, b)| a == b).count();
                println!(
                    "{kernel:?}: its portable twin's bits on {same} of {} features",
                    got.len()
                );
                assert!(!exact || &got == want, "{kernel:?} gives its portable twin's bits");
                let value = |b: &u32| f32::from_bits(*b);
                let scale = want.iter().map(value).fold(0.0f32, |m, v| m.max(v.abs()));
                let diff =
                    (want.iter().map(value).zip(got.iter().map(value))).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
                assert!(diff <= 0.02 * scale, "{kernel:?}: {diff} of {scale}");
                continue;
            };
            vo_testkit::cpu_lacks("bf16::the_same_bits_on_any_thread_count_and_kernel", feature_name);
            assert!(Bf16Encoder::new(&enc, kernel).is_err_and(|e| e.to_string().contains(feature_name)));
        }
    }

    /// Per layer, the bf16 output against f32 (the reference encoder): printed, and bounded.
    #[test]
    fn each_layer_is_near_f32() {
        let (enc, pair) = small(64, 128);
        let mut f32s = Vec::new();
        let mut scratch = enc.scratch();
        let mut feature = vec![0.0; enc.feature_len()];
        enc.forward_each(Pair::stacked(&pair), &mut feature, &mut scratch, 2, |_, _, out| {
            f32s.push(out.to_vec())
        })
        .unwrap();
        let kernels = [Bf16Kernel::best(), Bf16Kernel::Tiles, Bf16Kernel::Amx];
        for kernel in kernels.into_iter().filter(|k| k.available()) {
            let mut b = Bf16Encoder::new(&enc, kernel).unwrap();
            let mut errs = Vec::new();
            let mut out = vec![0.0; b.feature_len()];
            b.encode_each(Pair::stacked(&pair), &mut out, 2, |l, got| {
                let want = &f32s[l];
                let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                let diff = want.iter().zip(got).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
                errs.push(diff / scale);
            })
            .unwrap();
            let shown: Vec<String> = errs.iter().map(|e| format!("{e:.1e}")).collect();
            println!(
                "bf16 ({kernel:?}) vs f32, max|Δ|/max|f32| per layer: {}",
                shown.join(" ")
            );
            assert_eq!(errs.len(), 9);
            // bf16 keeps 8 bits: each layer's rounding is ≈ 2^-9 relative, and it compounds.
            assert!(errs.iter().all(|e| *e < 0.02), "{errs:?}");
            assert!(errs[0] < 0.005, "{errs:?}");
        }
    }
}
