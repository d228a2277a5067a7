//! Winograd F(4x4, 3x3) convolution (points 0, ±2, ±1/2, see [`super::cook_toom`]): 36
//! multiplications per 16 outputs and input channel instead of 144.
//!
//! Two kinds of layer take it: 3 x 3 stride 1 (pad 1), and 5 x 5 stride 2 (pad 2) split by
//! space-to-depth into a 3 x 3 stride-1 convolution over four times the channels: input
//! channel (c, py, px) is the phase `x[c, 2y + py, 2x + px]`, and its kernel
//! `w'[a, b] = w[2a + py, 2b + px]` (zero where that runs past 5), so
//! `out[y, x] = Σ w'[a, b] · phase[y + a − 1, x + b − 1]` — 36 x 4 = 144 multiplications per
//! 16 outputs and original channel instead of 400.
//!
//! Per block of up to 128 tiles, on all threads: the input transform `Bᵀ d B` of every tile
//! and channel, written straight into the packed B layout of 36 GEMMs (one per transform
//! position, lanes = 16 tiles); the GEMMs against the weights `G g Gᵀ`, transformed in f64 and
//! packed once at load; then `Aᵀ m A`, bias and activation into the output.

use super::cook_toom::CookToom;
use crate::chw::{ChwMut, ChwRef};
use crate::conv::Conv2d;
use crate::fast::layer::{ConvLayer, unpack};
use crate::kernels::gemm::{COut, b_len};
use crate::kernels::{Activation, AlignedBuf, Epilogue, Isa, NR, PackedA, gemm};
use vo_threads::Disjoint;

mod transforms;

const T: usize = 36;
/// Tiles per block: a transform position's B (channels x 128) stays in L2 during its GEMM,
/// and the weights are read once per block.
const MAX_BLOCK: usize = 128;

/// The two layer shapes Winograd takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// 3 x 3, stride 1, pad 1.
    Plain,
    /// 5 x 5, stride 2, pad 2, through space-to-depth.
    SpaceToDepth,
}

pub struct WinogradConv {
    kind: Kind,
    cin: usize,
    cout: usize,
    /// Channels of the 3 x 3 problem (cin, or 4 cin).
    kin: usize,
    /// `G g Gᵀ` per transform position: `cout x kin`, packed.
    u: Vec<PackedA>,
    bias: Vec<f32>,
    act: Activation,
}

/// Buffers of one layer call, shared by its threads (and by the layers of an encoder).
#[derive(Default)]
pub struct WinogradScratch {
    padded: AlignedBuf,
    v: AlignedBuf,
    m: AlignedBuf,
}

/// Geometry of one call.
#[derive(Clone, Copy)]
struct Geom {
    h: usize,
    w: usize,
    /// The 3 x 3 problem's plane (the phase size for space-to-depth).
    ph: usize,
    pw: usize,
    /// Output size (= the plane's).
    th: usize,
    tw: usize,
    /// The zero-padded plane a tile's 6 x 6 patch is read from: (4 th + 2) x (4 tw + 2).
    hp: usize,
    wp: usize,
}

impl Geom {
    fn tiles(&self) -> usize {
        self.th * self.tw
    }
}

impl WinogradConv {
    /// The Winograd form of `c`, if its shape is one of the two that take it.
    pub fn new(c: &Conv2d) -> Option<Self> {
        let kind = match (c.kernel, c.stride, c.padding) {
            (3, 1, 1) => Kind::Plain,
            (5, 2, 2) => Kind::SpaceToDepth,
            _ => return None,
        };
        let kin = if kind == Kind::Plain { c.cin } else { 4 * c.cin };
        let f = CookToom::f43();
        // The 3 x 3 kernel of (co, input channel of the 3 x 3 problem).
        let g3 = |co: usize, ck: usize, a: usize, b: usize| -> f64 {
            let k = c.kernel;
            let (ci, ky, kx) = match kind {
                Kind::Plain => (ck, a, b),
                Kind::SpaceToDepth => (ck / 4, 2 * a + (ck / 2) % 2, 2 * b + ck % 2),
            };
            if ky >= k || kx >= k {
                return 0.0;
            }
            c.weight[((co * c.cin + ci) * k + ky) * k + kx] as f64
        };
        // U[t = i·6 + j][co][ck] = (G g Gᵀ)[i][j], in f64 then f32.
        let mut u = vec![vec![0.0f32; c.cout * kin]; T];
        for co in 0..c.cout {
            for ck in 0..kin {
                let g: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|b| g3(co, ck, a, b)));
                for i in 0..6 {
                    for j in 0..6 {
                        let mut s = 0.0;
                        for (a, ga) in g.iter().enumerate() {
                            for (b, gab) in ga.iter().enumerate() {
                                s += f.g[i][a] * gab * f.g[j][b];
                            }
                        }
                        u[i * 6 + j][co * kin + ck] = s as f32;
                    }
                }
            }
        }
        Some(Self {
            kind,
            cin: c.cin,
            cout: c.cout,
            kin,
            u: u.iter().map(|m| PackedA::new(m, c.cout, kin)).collect(),
            bias: c.bias.clone(),
            act: c.activation,
        })
    }

    pub fn weight_bytes(&self) -> usize {
        self.u.iter().map(PackedA::bytes).sum()
    }

    fn geom(&self, h: usize, w: usize) -> Geom {
        let (ph, pw) = match self.kind {
            Kind::Plain => (h, w),
            Kind::SpaceToDepth => (h.div_ceil(2), w.div_ceil(2)),
        };
        let (th, tw) = (ph.div_ceil(4), pw.div_ceil(4));
        Geom {
            h,
            w,
            ph,
            pw,
            th,
            tw,
            hp: 4 * th + 2,
            wp: 4 * tw + 2,
        }
    }

    /// 4 x 4 output tiles for an `h x w` input.
    pub fn tiles(&self, h: usize, w: usize) -> usize {
        self.geom(h, w).tiles()
    }

    /// [`Self::forward`], reading the input unpadded or from a padded copy.
    fn forward_with(
        &self,
        isa: Isa,
        unpadded: bool,
        (input, h, w): (&[f32], usize, usize),
        out: &mut [f32],
        scratch: &mut WinogradScratch,
        threads: usize,
    ) {
        let g = self.geom(h, w);
        assert_eq!(input.len(), self.cin * h * w, "winograd input length");
        assert_eq!(out.len(), self.cout * g.ph * g.pw, "winograd output length");
        let threads = threads.max(1);
        let plane = g.hp * g.wp;
        let block = MAX_BLOCK.min(g.tiles().div_ceil(NR) * NR);
        if !unpadded {
            scratch.padded.resize(self.kin * plane);
        }
        scratch.v.resize(T * b_len(self.kin, block));
        scratch.m.resize(T * self.cout * block + NR);
        let blocks = g.tiles().div_ceil(block);
        let barrier = vo_threads::Barrier::new(threads);
        let run = Run {
            conv: self,
            isa,
            g,
            input,
            padded: Disjoint::new(&mut scratch.padded),
            v: Disjoint::new(&mut scratch.v),
            m: Disjoint::new(&mut scratch.m),
            o: Disjoint::new(out),
            barrier: &barrier,
            // One hand-out of items per phase: the padding, then three per block.
            phases: (0..1 + 3 * blocks).map(|_| vo_threads::Items::new()).collect(),
        };
        let run = &run;
        let work = move |_: usize| {
            let padded = (!unpadded).then(|| {
                run.phases[0].each(self.kin, 4, |ck| {
                    // SAFETY: the padding phase's channels go to one thread each.
                    let dst = unsafe { run.padded.slice_mut(ck * plane, plane) };
                    self.pad_channel(input, &run.g, ck, dst);
                });
                run.barrier.wait();
                // SAFETY: written before the barrier, only read after it.
                unsafe { run.padded.slice(0, self.kin * plane) }
            });
            for b in 0..blocks {
                let (p0, n) = (b * block, block.min(run.g.tiles() - b * block));
                run.block(b, p0, n, padded);
            }
        };
        vo_threads::run(threads, &work);
    }
}

/// One forward pass shared by its worker threads: the layer, its geometry and the scratch
/// they write, each phase's items handed out once.
struct Run<'a> {
    conv: &'a WinogradConv,
    isa: Isa,
    g: Geom,
    input: &'a [f32],
    padded: Disjoint<'a, f32>,
    /// The 36 packed Bs of a block: a channel's rows are spread over all of them, so a
    /// thread's part is not one slice and it writes through pointers.
    v: Disjoint<'a, f32>,
    m: Disjoint<'a, f32>,
    o: Disjoint<'a, f32>,
    barrier: &'a vo_threads::Barrier,
    phases: Vec<vo_threads::Items>,
}

impl Run<'_> {
    /// The three phases of block `b` (tiles `p0..p0 + n`), each ended by a barrier: each
    /// phase's items (channels, transform positions, output channels) go to one thread each.
    fn block(&self, b: usize, p0: usize, n: usize, padded: Option<&[f32]>) {
        let (c, g, isa) = (self.conv, &self.g, self.isa);
        let plane = g.hp * g.wp;
        match padded {
            Some(padded) => {
                let corners = WinogradConv::corners(g, p0, n);
                self.phases[1 + 3 * b].each(c.kin, 4, |ck| {
                    let plane = &padded[ck * plane..(ck + 1) * plane];
                    c.transform_in(isa, (plane, g.wp), (&corners, n), ck, &self.v);
                });
            }
            #[cfg(target_arch = "x86_64")]
            None => {
                let patches = c.patches(g, p0, n);
                self.phases[1 + 3 * b].each(c.kin, 4, |ck| {
                    c.transform_in_at(self.input, g, &patches, ck, n, &self.v);
                });
            }
            #[cfg(not(target_arch = "x86_64"))]
            None => unreachable!("unpadded reads are AVX-512 only"),
        }
        crate::kernels::fence();
        self.barrier.wait();
        let blen = b_len(c.kin, n);
        self.phases[2 + 3 * b].each(T, 1, |tp| {
            // SAFETY: V was written before the barrier and is only read in this phase.
            let vt = unsafe { self.v.slice(tp * blen, blen) };
            // SAFETY: M's matrix tp (cout x n, row stride n) is this thread's alone in this
            // phase.
            let mt = unsafe { self.m.slice_mut(tp * c.cout * n, c.cout * n) };
            gemm(
                isa,
                &c.u[tp],
                vt,
                COut { data: mt, n, ldc: n },
                0..c.u[tp].panels(),
                Epilogue::None,
            );
        });
        self.barrier.wait();
        // SAFETY: M was written before the barrier and is only read in this phase.
        let ms = unsafe { self.m.slice(0, self.m.len()) };
        let lanes = WinogradConv::out_lanes(g, p0, n);
        self.phases[3 + 3 * b].each(c.cout, 4, |co| {
            let plane = self.o.ptr(co * g.ph * g.pw, g.ph * g.pw);
            c.transform_out(isa, ms, (&lanes, n), co, (plane, g.pw));
        });
        self.barrier.wait();
    }
}

impl ConvLayer for WinogradConv {
    type Scratch = WinogradScratch;

    fn cout(&self) -> usize {
        self.cout
    }

    fn out_hw(&self, h: usize, w: usize) -> (usize, usize) {
        let g = self.geom(h, w);
        (g.ph, g.pw)
    }

    /// With AVX-512 the input transform gathers the patches from the input itself; the others
    /// read them from a zero-padded copy (AVX2 loads whole patch rows).
    fn forward(&self, isa: Isa, input: ChwRef<'_>, out: ChwMut<'_>, scratch: &mut WinogradScratch, threads: usize) {
        let ((h, w), out) = unpack(self, self.cin, input, out);
        let unpadded = cfg!(target_arch = "x86_64") && isa == Isa::Avx512;
        let input = input.contiguous();
        self.forward_with(isa, unpadded, (&input[..], h, w), out, scratch, threads)
    }
}

#[cfg(test)]
mod tests;
