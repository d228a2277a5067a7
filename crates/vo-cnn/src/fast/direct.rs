//! A convolution as packed GEMMs: the weights packed once at load, the input split once into
//! its padded stride phases, each block of output pixels' im2col copied from them straight
//! into the packed panel layout, one KC block at a time, so nothing is re-packed per tile and
//! a block's columns stay in L2.

use crate::chw::{ChwMut, ChwRef};
use crate::conv::Conv2d;
use crate::fast::layer::{ConvLayer, unpack};
use crate::kernels::gemm::{CPtr, KC, b_len, gemm_block, k_blocks};
use crate::kernels::im2col::{PanelRuns, Phase, Phases, phase_plane};
use crate::kernels::{Activation, Epilogue, Isa, MR, NR, PackedA};
use vo_threads::Disjoint;

/// Output pixels per block (whole panels): its B block (KC x NB) is 96 KB.
const NB: usize = 12 * NR;

pub struct DirectConv {
    /// Geometry only (its weights are in `a`).
    geom: Conv2d,
    a: PackedA,
    bias: Vec<f32>,
    act: Activation,
}

/// What every block of one forward pass shares: the phase planes, the output grid
/// (`ow` columns, `n` pixels) and where the results go.
#[derive(Clone, Copy)]
struct Job<'a> {
    isa: Isa,
    ph: &'a Phases,
    planes: &'a [f32],
    ow: usize,
    n: usize,
    out: &'a Disjoint<'a, f32>,
    epi: Epilogue<'a>,
}

/// Per-thread buffers (one packed B block each) and the input's phase planes.
#[derive(Default)]
pub struct DirectScratch {
    bufs: Vec<crate::kernels::AlignedBuf>,
    planes: crate::kernels::AlignedBuf,
}

impl DirectConv {
    pub fn new(c: &Conv2d) -> Self {
        let k = c.cin * c.kernel * c.kernel;
        Self {
            a: PackedA::new(&c.weight, c.cout, k),
            bias: c.bias.clone(),
            act: c.activation,
            geom: Conv2d {
                weight: Vec::new(),
                bias: Vec::new(),
                ..c.clone()
            },
        }
    }

    pub fn weight_bytes(&self) -> usize {
        self.a.bytes()
    }

    /// Packs block `kb` of B for the block's panels (`px`) into `dst` (`kc x nb`, panels),
    /// from the phase planes `planes` shaped `ph`.
    fn pack(ph: &Phases, planes: &[f32], kb: (usize, usize), px: &[PanelRuns], dst: &mut [f32]) {
        let (k0, kc) = kb;
        for kk in 0..kc {
            let src = &planes[ph.row_base(k0 + kk)..];
            for (pl, p) in px.iter().enumerate() {
                let at = (pl * kc + kk) * NR;
                let row: &mut [f32; NR] = (&mut dst[at..at + NR]).try_into().expect("16 floats");
                p.copy(src, row);
            }
        }
    }

    /// Output pixel block `b`, the rows of `panels`, into the job's output.
    fn block(&self, job: &Job<'_>, b: usize, panels: std::ops::Range<usize>, buf: &mut [f32]) {
        let Job {
            isa,
            ph,
            planes,
            ow,
            n,
            out,
            epi,
        } = *job;
        let (p0, nb) = (b * NB, NB.min(n - b * NB));
        let rows = panels.start * MR..(panels.end * MR).min(self.cout());
        let c = CPtr {
            c: out.ptr(rows.start * n + p0, (rows.len() - 1) * n + nb),
            n: nb,
            ldc: n,
        };
        let px: Vec<PanelRuns> = (0..nb.div_ceil(NR))
            .map(|q| PanelRuns::new(p0 + q * NR, n, ow, ph.cols))
            .collect();
        for (bi, kb) in k_blocks(self.a.k).enumerate() {
            Self::pack(ph, planes, kb, &px, buf);
            // SAFETY: rows of `panels` x columns p0..p0 + nb of the `cout x n` output (inside
            // it: checked by `ptr`) belong to this call alone.
            unsafe { gemm_block(isa, (&self.a, bi), buf, c, panels.clone(), epi) };
        }
    }

    /// Splits `x` into the phase planes `ph` (this thread's share `t` of `threads`).
    fn split(&self, x: ChwRef<'_>, ph: &Phases, planes: &Disjoint<f32>, (t, threads): (usize, usize)) {
        let (s, count) = (ph.stride, self.geom.cin * ph.per_channel());
        for i in (count * t / threads)..(count * (t + 1) / threads) {
            let (ci, py, px) = (i / (s * s), (i / s) % s, i % s);
            // SAFETY: plane i is this thread's alone until the callers' barrier.
            let plane = unsafe { planes.slice_mut(i * ph.plane_len(), ph.plane_len()) };
            let pad = self.geom.padding;
            phase_plane(x, ci, Phase { s, pad, py, px }, ph.cols, plane);
        }
    }
}

impl ConvLayer for DirectConv {
    type Scratch = DirectScratch;

    fn cout(&self) -> usize {
        self.geom.cout
    }

    fn out_hw(&self, h: usize, w: usize) -> (usize, usize) {
        self.geom.out_hw(h, w)
    }

    fn forward(&self, isa: Isa, input: ChwRef<'_>, out: ChwMut<'_>, scratch: &mut DirectScratch, threads: usize) {
        let x = input;
        let ((h, w), out) = unpack(self, self.geom.cin, input, out);
        let (oh, ow) = self.out_hw(h, w);
        let n = oh * ow;
        let threads = threads.max(1);
        scratch.bufs.resize_with(threads.max(scratch.bufs.len()), || {
            crate::kernels::AlignedBuf::zeroed(b_len(KC, NB))
        });
        let ph = Phases::new(self.geom.stride, self.geom.kernel, (oh, ow));
        let count = self.geom.cin * ph.per_channel() * ph.plane_len();
        scratch.planes.resize(count);
        let planes = Disjoint::new(&mut scratch.planes);
        let barrier = vo_threads::Barrier::new(threads);
        let blocks = n.div_ceil(NB);
        let epi = Epilogue::BiasAct(&self.bias, self.act);
        let out = Disjoint::new(out);
        let out = &out;
        let items = vo_threads::Items::new();
        let items = &items;
        let panels = self.a.panels();
        // Few pixels (late layers): every thread takes all of them for its share of the rows.
        let by_rows = blocks < 2 * threads && threads > 1;
        let per = panels.div_ceil(threads);
        let bufs = Disjoint::new(&mut scratch.bufs[..threads]);
        vo_threads::run(threads, &|t| {
            // SAFETY: buffer t is thread t's alone.
            let buf: &mut [f32] = unsafe { bufs.item_mut(t) };
            self.split(x, &ph, &planes, (t, threads));
            barrier.wait();
            // SAFETY: written before the barrier, only read after it.
            let planes = unsafe { planes.slice(0, count) };
            let job = Job {
                isa,
                ph: &ph,
                planes,
                ow,
                n,
                out,
                epi,
            };
            if by_rows {
                let rows = (t * per).min(panels)..((t + 1) * per).min(panels);
                if !rows.is_empty() {
                    for b in 0..blocks {
                        self.block(&job, b, rows.clone(), buf);
                    }
                }
                return;
            }
            // Blocks from a shared counter: a thread that shares its core with another
            // process takes fewer; each block is computed the same way by anyone.
            items.each(blocks, 1, |b| {
                self.block(&job, b, 0..panels, buf);
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::tests::{naive, random, random_conv, worst};
    use vo_core::rng::SplitMix64;

    /// Against a direct convolution in f64, for odd sizes, paddings, strides and channel
    /// counts off the panel widths, on 1-3 threads and every ISA this CPU has.
    #[test]
    fn matches_direct_convolution_for_odd_shapes() {
        let mut rng = SplitMix64::new(12);
        let cases = [
            (3, 5, 3, 1, 1, 7, 9, Activation::None),
            (6, 16, 7, 2, 3, 37, 45, Activation::Relu),
            (4, 3, 3, 2, 1, 5, 4, Activation::Relu),
            (5, 7, 1, 1, 0, 6, 6, Activation::None),
            (17, 70, 3, 2, 1, 25, 77, Activation::LeakyRelu(0.1)),
            (3, 9, 5, 2, 2, 1, 3, Activation::None),
        ];
        for (cin, cout, k, s, p, h, w, act) in cases {
            let c = random_conv(&mut rng, cin, cout, k, s, p, act);
            let x = random(&mut rng, cin * h * w, 1.0);
            let want = naive(&c, &x, h, w);
            let d = DirectConv::new(&c);
            for isa in [Isa::Generic, Isa::Avx2, Isa::Avx512]
                .into_iter()
                .filter(|i| i.available())
            {
                for threads in [1, 2, 3] {
                    let out = d.forward_new(isa, ChwRef::new(&x, cin, h, w), &mut DirectScratch::default(), threads);
                    let worst = worst(&out, &want);
                    assert!(
                        worst < 1e-5,
                        "{cin}->{cout} k{k} s{s} p{p} {h}x{w} {isa:?} {threads} threads: {worst}"
                    );
                }
            }
        }
    }

    /// Two threads sharing the phase planes, their packing buffers and the output, by rows
    /// (few pixels) and by pixel blocks: small enough for Miri (`tools/check/miri.sh`).
    #[test]
    fn threads_share_the_scratch_soundly() {
        let mut rng = SplitMix64::new(14);
        for (cin, cout, h, w) in [(3, 9, 5, 7), (2, 3, 50, 50)] {
            let c = random_conv(&mut rng, cin, cout, 3, 2, 1, Activation::Relu);
            let x = random(&mut rng, cin * h * w, 1.0);
            let want = naive(&c, &x, h, w);
            let d = DirectConv::new(&c);
            let out = d.forward_new(
                Isa::Generic,
                ChwRef::new(&x, cin, h, w),
                &mut DirectScratch::default(),
                2,
            );
            assert!(worst(&out, &want) < 1e-4, "{cin}->{cout} {h}x{w}");
        }
    }
}
