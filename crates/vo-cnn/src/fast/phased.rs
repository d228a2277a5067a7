//! A stride-2 convolution with few input channels computed directly on the input's four
//! stride phases ([`crate::kernels::phased`]): no im2col. conv1 (6 input channels, 7 x 7) is
//! the layer it is for; AVX-512 and AVX2 (elsewhere the packed GEMM takes the layer).

use crate::chw::{ChwMut, ChwRef};
use crate::conv::Conv2d;
use crate::fast::layer::{ConvLayer, unpack};
use crate::kernels::im2col::Phase;
use crate::kernels::phased::{self, CO, CO_WIDE, PX};
use crate::kernels::{Activation, Isa};
use vo_threads::Disjoint;

/// At most this many multiply-adds per output: beyond it the GEMM's reuse of each gathered
/// column pays for the gathering.
const MAX_TAPS: usize = 512;

pub struct PhasedConv {
    cin: usize,
    cout: usize,
    k: usize,
    padding: usize,
    /// `[co block][ci][ky][kx][block]`: a block's weights contiguous (conv1: 9 KiB for the
    /// 8 channels of an AVX2 block, 74 KiB for the 64 of an AVX-512 one).
    weights: crate::kernels::AlignedBuf,
    /// Output channels per block: [`CO_WIDE`] for the AVX-512 kernel, [`CO`] for AVX2's.
    block: usize,
    cout_padded: usize,
    /// One per padded channel, zero past `cout`: a block's biases are a slice of it.
    bias: Vec<f32>,
    act: Activation,
}

/// The phase planes of one call, and each thread's row buffer of the AVX-512 kernel.
#[derive(Default)]
pub struct PhasedScratch {
    planes: crate::kernels::AlignedBuf,
    rows: crate::kernels::AlignedBuf,
}

impl PhasedConv {
    /// The phased form of `c`, if it is stride 2 with few taps and `isa` runs the kernel.
    pub fn new(c: &Conv2d, isa: Isa) -> Option<Self> {
        if !matches!(isa, Isa::Avx512 | Isa::Avx2) || c.stride != 2 || c.cin * c.kernel * c.kernel > MAX_TAPS {
            return None;
        }
        let k = c.kernel;
        let block = if isa == Isa::Avx512 { CO_WIDE } else { CO };
        let cout_padded = c.cout.div_ceil(block) * block;
        let taps = c.cin * k * k;
        let mut weights = crate::kernels::AlignedBuf::zeroed(taps * cout_padded);
        for co in 0..c.cout {
            for t in 0..taps {
                weights[((co / block) * taps + t) * block + co % block] = c.weight[co * taps + t];
            }
        }
        Some(Self {
            cin: c.cin,
            cout: c.cout,
            k,
            padding: c.padding,
            weights,
            block,
            cout_padded,
            bias: (0..cout_padded)
                .map(|co| c.bias.get(co).copied().unwrap_or(0.0))
                .collect(),
            act: c.activation,
        })
    }

    /// Plane rows and columns: every tap of every output, and a whole [`PX`] step past `ow`.
    fn plane_hw(&self, oh: usize, ow: usize) -> (usize, usize) {
        let reach = (self.k - 1) / 2;
        (oh + reach, ow.div_ceil(PX) * PX + reach)
    }

    /// Plane `i` = (ci, py, px) of the split: `plane[r][c] = input[ci][2r + py - pad][2c + px
    /// - pad]`, zero outside.
    fn split_plane(&self, x: ChwRef<'_>, i: usize, pw: usize, plane: &mut [f32]) {
        let (ci, py, px) = (i / 4, (i / 2) % 2, i % 2);
        let phase = Phase {
            s: 2,
            pad: self.padding,
            py,
            px,
        };
        crate::kernels::im2col::phase_plane(x, ci, phase, pw, plane);
    }

    /// Output row `y` of channel block `b`, from the input's phase planes.
    fn row(&self, job: &Job<'_>, (y, b): (usize, usize), buf: &mut [f32]) {
        let Job {
            isa,
            planes,
            plane_hw: (ph, pw),
            out_hw: (oh, ow),
            o,
        } = *job;
        let (co0, taps) = (b * self.block, self.cin * self.k * self.k);
        let cos = self.block.min(self.cout - co0);
        let row = phased::Row {
            planes,
            ph,
            pw,
            cin: self.cin,
            k: self.k,
            weights: &self.weights[co0 * taps..(co0 + self.block) * taps],
            bias: &self.bias[co0..co0 + self.block],
            cos,
            act: self.act,
            y,
            ow,
        };
        #[cfg(target_arch = "x86_64")]
        if isa == Isa::Avx512 {
            let first = o.ptr((co0 * oh + y) * ow, (cos - 1) * oh * ow + ow);
            // SAFETY: the planes are as the kernel needs (`plane_hw`); the block's
            // weights start on a cache line (blocks of CO_WIDE x taps floats in an
            // aligned buffer); row y of the block's `cos` channels is this item's.
            unsafe { phased::row_channels_avx512(&row, first, oh * ow, buf) };
        } else {
            let rows: [*mut f32; CO] = std::array::from_fn(|c| o.ptr(((co0 + c.min(cos - 1)) * oh + y) * ow, ow));
            // SAFETY: as above, for the AVX2 kernel's 8-channel block.
            unsafe { phased::row_avx2(&row, rows) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = row;
    }
}

/// What every output row of one forward pass shares: the phase planes (`plane_hw`), the
/// output's shape and the output.
#[derive(Clone, Copy)]
struct Job<'a> {
    isa: Isa,
    planes: &'a [f32],
    plane_hw: (usize, usize),
    out_hw: (usize, usize),
    o: &'a Disjoint<'a, f32>,
}

impl ConvLayer for PhasedConv {
    type Scratch = PhasedScratch;

    fn cout(&self) -> usize {
        self.cout
    }

    fn out_hw(&self, h: usize, w: usize) -> (usize, usize) {
        let o = |n: usize| (n + 2 * self.padding - self.k) / 2 + 1;
        (o(h), o(w))
    }

    fn forward(&self, isa: Isa, input: ChwRef<'_>, out: ChwMut<'_>, scratch: &mut PhasedScratch, threads: usize) {
        let x = input;
        let ((h, w), out) = unpack(self, self.cin, input, out);
        assert!(
            matches!(isa, Isa::Avx512 | Isa::Avx2) && isa.available(),
            "the phased kernel is AVX-512 or AVX2"
        );
        assert_eq!(
            self.block,
            if isa == Isa::Avx512 { CO_WIDE } else { CO },
            "weights laid out for another ISA's kernel"
        );
        let (oh, ow) = self.out_hw(h, w);
        let (ph, pw) = self.plane_hw(oh, ow);
        scratch.planes.resize(self.cin * 4 * ph * pw);
        let count = self.cin * 4;
        let split = Disjoint::new(&mut scratch.planes);
        let split = &split;
        let row_len = if isa == Isa::Avx512 {
            phased::channels_buf_len(ow)
        } else {
            0
        };
        scratch.rows.resize(threads * row_len);
        let rows_buf = Disjoint::new(&mut scratch.rows);
        let rows_buf = &rows_buf;
        let blocks = self.cout_padded / self.block;
        let items = vo_threads::Items::new();
        let o = Disjoint::new(out);
        let o = &o;
        let barrier = vo_threads::Barrier::new(threads);
        vo_threads::run(threads, &|t| {
            for i in (count * t / threads)..(count * (t + 1) / threads) {
                // SAFETY: plane i is this thread's alone until the barrier.
                let plane = unsafe { split.slice_mut(i * ph * pw, ph * pw) };
                self.split_plane(x, i, pw, plane);
            }
            barrier.wait();
            // SAFETY: written before the barrier, only read after it.
            let planes = unsafe { split.slice(0, count * ph * pw) };
            // SAFETY: row buffer t is thread t's alone.
            let buf = unsafe { rows_buf.slice_mut(t * row_len, row_len) };
            let job = Job {
                isa,
                planes,
                plane_hw: (ph, pw),
                out_hw: (oh, ow),
                o,
            };
            items.each(oh * blocks, 1, |item| {
                self.row(&job, (item / blocks, item % blocks), buf)
            });
            crate::kernels::fence();
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::tests::{naive, random, random_conv, worst};
    use vo_core::rng::SplitMix64;

    /// Against a direct convolution in f64 for odd sizes, channel counts off the block, each
    /// activation, 1-3 threads (the same bits on each), one scratch throughout.
    #[test]
    fn matches_direct_convolution_for_odd_shapes() {
        let isas: Vec<Isa> = [Isa::Avx512, Isa::Avx2].into_iter().filter(|i| i.available()).collect();
        if isas.is_empty() {
            vo_testkit::cpu_lacks(
                "fast::phased::matches_direct_convolution_for_odd_shapes",
                "AVX-512 or AVX2",
            );
        }
        for isa in isas {
            check_odd_shapes(isa);
        }
    }

    fn check_odd_shapes(isa: Isa) {
        let mut rng = SplitMix64::new(13);
        let cases = [
            (6, 64, 7, 3, 37, 45, Activation::Relu),
            (3, 5, 3, 1, 7, 9, Activation::None),
            (2, 13, 5, 2, 1, 33, Activation::LeakyRelu(0.1)),
            (6, 9, 7, 3, 64, 70, Activation::None),
            (1, 4, 5, 2, 2, 3, Activation::None),
        ];
        // One scratch for all cases: a larger call's leftovers must not leak into a smaller one.
        let mut scratch = PhasedScratch::default();
        for (cin, cout, k, p, h, w, act) in cases {
            let c = random_conv(&mut rng, cin, cout, k, 2, p, act);
            let x = random(&mut rng, cin * h * w, 1.0);
            let want = naive(&c, &x, h, w);
            let pc = PhasedConv::new(&c, isa).unwrap();
            assert_eq!(pc.out_hw(h, w), c.out_hw(h, w));
            let mut first: Option<Vec<f32>> = None;
            for threads in [1, 2, 3] {
                let out = pc.forward_new(isa, ChwRef::new(&x, cin, h, w), &mut scratch, threads);
                let worst = worst(&out, &want);
                assert!(
                    worst < 1e-5,
                    "{isa:?} {cin}->{cout} k{k} p{p} {h}x{w} {threads} threads: {worst}"
                );
                match &first {
                    None => first = Some(out),
                    Some(f) => assert!(f.iter().zip(&out).all(|(a, b)| a.to_bits() == b.to_bits())),
                }
            }
        }
    }
}
