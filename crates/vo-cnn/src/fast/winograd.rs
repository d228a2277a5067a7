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
use crate::conv::Conv2d;
use crate::kernels::gemm::{b_index, b_len};
use crate::kernels::winograd::{self, OutLane, Patches};
use crate::kernels::{Activation, AlignedBuf, Epilogue, Isa, NR, PackedA, gemm};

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

struct Shared(*mut f32);
// SAFETY: the phases of a block write disjoint parts (channels, transform positions, output
// channels) between barriers; see `forward`.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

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

    pub fn cout(&self) -> usize {
        self.cout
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

    /// Output (H, W) for an `h x w` input.
    pub fn out_hw(&self, h: usize, w: usize) -> (usize, usize) {
        let g = self.geom(h, w);
        (g.ph, g.pw)
    }

    /// The zero-padded plane of 3 x 3-problem channel `ck` (its phase, for space-to-depth).
    fn pad_channel(&self, input: &[f32], g: &Geom, ck: usize, dst: &mut [f32]) {
        let (h, w, wp) = (g.h, g.w, g.wp);
        // The border only: the top row, the rows below the plane, and each row's margins.
        dst[..wp].fill(0.0);
        dst[(g.ph + 1) * wp..].fill(0.0);
        for y in 0..g.ph {
            let row = &mut dst[(y + 1) * wp..(y + 2) * wp];
            row[0] = 0.0;
            row[1 + g.pw..].fill(0.0);
        }
        match self.kind {
            Kind::Plain => {
                let src = &input[ck * h * w..(ck + 1) * h * w];
                for (y, s) in src.chunks_exact(w).enumerate() {
                    dst[(y + 1) * wp + 1..(y + 1) * wp + 1 + w].copy_from_slice(s);
                }
            }
            Kind::SpaceToDepth => {
                let (ci, py, px) = (ck / 4, (ck / 2) % 2, ck % 2);
                let src = &input[ci * h * w..(ci + 1) * h * w];
                // Columns px, px + 2, ... of the input: (w - px).div_ceil(2) of them.
                let cols = (w - px).div_ceil(2);
                for y in 0..g.ph {
                    let d = &mut dst[(y + 1) * wp + 1..(y + 1) * wp + 1 + g.pw];
                    let iy = 2 * y + py;
                    if iy >= h {
                        d.fill(0.0);
                        continue;
                    }
                    crate::kernels::im2col::strided_copy(&src[iy * w + px..(iy + 1) * w], 2, &mut d[..cols]);
                    d[cols..].fill(0.0);
                }
            }
        }
    }

    /// Each panel's lanes' patch corners for the tiles `p0..p0 + n` (lanes past n repeat
    /// the last tile): computed once per block, used for every channel.
    fn corners(g: &Geom, p0: usize, n: usize) -> Vec<[u32; NR]> {
        (0..n.div_ceil(NR))
            .map(|q| {
                std::array::from_fn(|l| {
                    let p = p0 + (q * NR + l).min(n - 1);
                    ((p / g.tw) * 4 * g.wp + (p % g.tw) * 4) as u32
                })
            })
            .collect()
    }

    /// Input transform of channel `ck` for the block's tiles into `v` (its 36 packed Bs).
    #[allow(clippy::too_many_arguments)]
    fn transform_in(
        &self,
        isa: Isa,
        plane: &[f32],
        wp: usize,
        corners: &[[u32; NR]],
        ck: usize,
        n: usize,
        v: &mut [f32],
    ) {
        let (row0, step, blen) = self.b_rows(ck, n);
        assert!(v.len() >= T * blen);
        for (q, base) in corners.iter().enumerate() {
            let at = row0 + q * step;
            // SAFETY: a tile's patch starts at (4 ty, 4 tx) of the (4 th + 2) x (4 tw + 2)
            // plane; row `at` of each of the 36 packed Bs is inside `v`.
            unsafe { winograd::input16(isa, plane, wp, base, v.as_mut_ptr().add(at), blen) };
        }
    }

    /// Row ck of every panel of the block's packed Bs, `b_index(ck, q · NR) = row0 + q ·
    /// step`, and the length of one packed B.
    fn b_rows(&self, ck: usize, n: usize) -> (usize, usize, usize) {
        let panels = n.div_ceil(NR);
        let row0 = b_index(self.kin, panels, ck, 0);
        let step = if panels > 1 {
            b_index(self.kin, panels, ck, NR) - row0
        } else {
            0
        };
        (row0, step, b_len(self.kin, n))
    }

    /// Each panel's patches in the unpadded input, per phase `2 py + px` (one for `Plain`),
    /// for the tiles `p0..p0 + n` (lanes past n repeat the last tile).
    #[cfg(target_arch = "x86_64")]
    fn patches(&self, g: &Geom, p0: usize, n: usize) -> Vec<[Patches; 4]> {
        let (s, rs) = match self.kind {
            Kind::Plain => (1, g.w),
            Kind::SpaceToDepth => (2, 2 * g.w),
        };
        let phase = |tiles: &[usize; NR], py: usize, px: usize| {
            // The phase's rows and columns inside the input.
            let (rows, cols) = ((g.h - py).div_ceil(s) as i32, (g.w - px).div_ceil(s) as i32);
            let mut at = Patches {
                rs: rs as i32,
                cs: s as i32,
                ..Patches::default()
            };
            for (l, &p) in tiles.iter().enumerate() {
                let (y0, x0) = ((p / g.tw * 4) as i32 - 1, (p % g.tw * 4) as i32 - 1);
                at.base[l] = y0 * rs as i32 + x0 * s as i32;
                for k in 0..6 {
                    at.rows[k] |= u16::from((0..rows).contains(&(y0 + k as i32))) << l;
                    at.cols[k] |= u16::from((0..cols).contains(&(x0 + k as i32))) << l;
                }
            }
            at
        };
        (0..n.div_ceil(NR))
            .map(|q| {
                let tiles: [usize; NR] = std::array::from_fn(|l| p0 + (q * NR + l).min(n - 1));
                std::array::from_fn(|ph| phase(&tiles, ph / 2, ph % 2))
            })
            .collect()
    }

    /// [`Self::transform_in`] from the unpadded input (AVX-512 only).
    #[cfg(target_arch = "x86_64")]
    fn transform_in_at(&self, input: &[f32], g: &Geom, patches: &[[Patches; 4]], ck: usize, n: usize, v: &mut [f32]) {
        let (src, phase) = match self.kind {
            Kind::Plain => (ck * g.h * g.w, 0),
            Kind::SpaceToDepth => {
                let (ci, py, px) = (ck / 4, (ck / 2) % 2, ck % 2);
                (ci * g.h * g.w + py * g.w + px, 2 * py + px)
            }
        };
        let (row0, step, blen) = self.b_rows(ck, n);
        assert!(v.len() >= T * blen && input.len() == self.cin * g.h * g.w);
        for (q, p) in patches.iter().enumerate() {
            // SAFETY: AVX-512 was detected (the caller's `isa`); the masks select elements of
            // channel ck's phase inside `input` (see `patches`); rows `row0 + q · step` of
            // the 36 packed Bs lie inside `v`.
            unsafe {
                winograd::input16_at(
                    input.as_ptr().add(src),
                    &p[phase],
                    v.as_mut_ptr().add(row0 + q * step),
                    blen,
                )
            };
        }
    }

    /// Where each panel's lanes write within an output channel (computed once per block).
    fn out_lanes(g: &Geom, p0: usize, n: usize) -> Vec<[OutLane; NR]> {
        (0..n.div_ceil(NR))
            .map(|q| {
                std::array::from_fn(|l| {
                    if q * NR + l >= n {
                        return OutLane::default();
                    }
                    let p = p0 + q * NR + l;
                    let (oy, ox) = ((p / g.tw) * 4, (p % g.tw) * 4);
                    OutLane {
                        off: (oy * g.pw + ox) as u32,
                        rows: (g.ph - oy).min(4) as u8,
                        cols: (g.pw - ox).min(4) as u8,
                    }
                })
            })
            .collect()
    }

    /// Output transform of output channel `co` for the block's tiles into its plane `out`.
    #[allow(clippy::too_many_arguments)]
    fn transform_out(
        &self,
        isa: Isa,
        m: &[f32],
        pw: usize,
        lanes: &[[OutLane; NR]],
        co: usize,
        n: usize,
        out: *mut f32,
    ) {
        let stride = self.cout * n;
        // M carries NR floats of slack at its end, so a partial panel's 16 lanes are in bounds.
        assert!(m.len() >= (T - 1) * stride + self.cout * n + NR);
        for (q, lanes) in lanes.iter().enumerate() {
            // SAFETY: 36 rows of 16 from co · n + q · NR at stride cout · n lie inside m; each
            // lane writes its tile's part inside this output channel's plane, which is this
            // thread's alone in this phase.
            unsafe {
                winograd::output16(
                    isa,
                    m.as_ptr().add(co * n + q * NR),
                    stride,
                    self.bias[co],
                    self.act,
                    pw,
                    lanes,
                    out,
                )
            };
        }
    }

    /// `input`: `cin x h x w`; `out`: `cout x oh x ow` ([`WinogradConv::out_hw`]).
    ///
    /// With AVX-512 the input transform gathers the patches from `input` itself; the others
    /// read them from a zero-padded copy (AVX2 loads whole patch rows).
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        isa: Isa,
        input: &[f32],
        h: usize,
        w: usize,
        out: &mut [f32],
        scratch: &mut WinogradScratch,
        threads: usize,
    ) {
        let unpadded = cfg!(target_arch = "x86_64") && isa == Isa::Avx512;
        self.forward_with(isa, unpadded, (input, h, w), out, scratch, threads)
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
        let (padded, v, m, o) = (
            Shared(scratch.padded.as_mut_ptr()),
            Shared(scratch.v.as_mut_ptr()),
            Shared(scratch.m.as_mut_ptr()),
            Shared(out.as_mut_ptr()),
        );
        let (padded, v, m, o) = (&padded, &v, &m, &o);
        let barrier = vo_threads::Barrier::new(threads);
        let barrier = &barrier;
        let blocks = g.tiles().div_ceil(block);
        // One hand-out of items per phase: the padding, then three per block.
        let phases: Vec<vo_threads::Items> = (0..1 + 3 * blocks).map(|_| vo_threads::Items::new()).collect();
        let phases = &phases;
        let (vlen, mlen) = (scratch.v.len(), scratch.m.len());
        let work = move |_: usize| {
            // SAFETY (all slices below): each phase's items (channels, transform positions,
            // output channels) go to one thread each, and a barrier separates the phases.
            let padded = (!unpadded).then(|| {
                phases[0].each(self.kin, 4, |ck| {
                    let dst = unsafe { std::slice::from_raw_parts_mut(padded.0.add(ck * plane), plane) };
                    self.pad_channel(input, &g, ck, dst);
                });
                barrier.wait();
                unsafe { std::slice::from_raw_parts(padded.0, self.kin * plane) }
            });
            for b in 0..blocks {
                let (p0, n) = (b * block, block.min(g.tiles() - b * block));
                let vs = unsafe { std::slice::from_raw_parts_mut(v.0, vlen) };
                match padded {
                    Some(padded) => {
                        let corners = Self::corners(&g, p0, n);
                        phases[1 + 3 * b].each(self.kin, 4, |ck| {
                            let plane = &padded[ck * plane..(ck + 1) * plane];
                            self.transform_in(isa, plane, g.wp, &corners, ck, n, vs);
                        });
                    }
                    #[cfg(target_arch = "x86_64")]
                    None => {
                        let patches = self.patches(&g, p0, n);
                        phases[1 + 3 * b].each(self.kin, 4, |ck| {
                            self.transform_in_at(input, &g, &patches, ck, n, vs);
                        });
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    None => unreachable!("unpadded reads are AVX-512 only"),
                }
                crate::kernels::fence();
                barrier.wait();
                let blen = b_len(self.kin, n);
                phases[2 + 3 * b].each(T, 1, |tp| {
                    let vt = unsafe { std::slice::from_raw_parts(v.0.add(tp * blen), blen) };
                    // SAFETY: M's matrix tp (cout x n) is this thread's alone in this phase.
                    unsafe {
                        gemm(
                            isa,
                            &self.u[tp],
                            vt,
                            n,
                            m.0.add(tp * self.cout * n),
                            n,
                            0..self.u[tp].panels(),
                            Epilogue::None,
                        );
                    }
                });
                barrier.wait();
                let ms = unsafe { std::slice::from_raw_parts(m.0, mlen) };
                let lanes = Self::out_lanes(&g, p0, n);
                phases[3 + 3 * b].each(self.cout, 4, |co| {
                    let plane = unsafe { o.0.add(co * g.ph * g.pw) };
                    self.transform_out(isa, ms, g.pw, &lanes, co, n, plane);
                });
                barrier.wait();
            }
        };
        vo_threads::run(threads, &work);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::tests::{naive, random, random_conv, worst};
    use vo_core::rng::SplitMix64;

    /// AVX-512 reading the input unpadded gives the bits of reading a padded copy: odd sizes
    /// (a stride-2 phase one row or column short), both kinds, tails of panels and blocks.
    #[test]
    fn unpadded_reads_give_the_padded_bits() {
        if !Isa::Avx512.available() {
            vo_testkit::cpu_lacks("fast::winograd::unpadded_reads_give_the_padded_bits", "AVX-512");
            return;
        }
        let mut rng = SplitMix64::new(12);
        for (cin, cout, k, s, p, h, w) in [
            (3, 5, 3, 1, 1, 7, 9),
            (5, 9, 5, 2, 2, 11, 13),
            (4, 16, 5, 2, 2, 46, 38),
            (6, 8, 5, 2, 2, 93, 301),
            (17, 20, 3, 1, 1, 50, 70),
        ] {
            let c = random_conv(&mut rng, cin, cout, k, s, p, Activation::LeakyRelu(0.1));
            let x = random(&mut rng, cin * h * w, 1.0);
            let wg = WinogradConv::new(&c).unwrap();
            let (oh, ow) = wg.out_hw(h, w);
            let mut scratch = WinogradScratch::default();
            for threads in [1, 2] {
                let (mut a, mut b) = (vec![f32::NAN; cout * oh * ow], vec![f32::NAN; cout * oh * ow]);
                wg.forward_with(Isa::Avx512, true, (&x, h, w), &mut a, &mut scratch, threads);
                wg.forward_with(Isa::Avx512, false, (&x, h, w), &mut b, &mut scratch, threads);
                assert!(
                    a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{cin}->{cout} k{k} {h}x{w} on {threads} threads"
                );
            }
        }
    }

    /// Both kinds against a direct convolution in f64, for sizes that are not multiples of
    /// the tile (4) or the block, channel counts off the vector width, each activation, on
    /// 1-3 threads and every ISA this CPU has.
    #[test]
    fn matches_direct_convolution_for_odd_shapes() {
        let mut rng = SplitMix64::new(11);
        let cases = [
            (3, 5, 3, 1, 1, 7, 9, Activation::None),
            (16, 24, 3, 1, 1, 23, 76, Activation::Relu),
            (5, 9, 5, 2, 2, 11, 13, Activation::LeakyRelu(0.1)),
            (4, 16, 5, 2, 2, 46, 38, Activation::Relu),
            (7, 3, 3, 1, 1, 1, 1, Activation::None),
            (33, 17, 3, 1, 1, 50, 70, Activation::LeakyRelu(0.2)),
        ];
        // One scratch for all cases: a larger call's leftovers must not leak into a smaller one.
        let mut scratch = WinogradScratch::default();
        for (cin, cout, k, s, p, h, w, act) in cases {
            let c = random_conv(&mut rng, cin, cout, k, s, p, act);
            let x = random(&mut rng, cin * h * w, 1.0);
            let want = naive(&c, &x, h, w);
            let wg = WinogradConv::new(&c).unwrap();
            assert_eq!(wg.out_hw(h, w), c.out_hw(h, w));
            let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for isa in [Isa::Generic, Isa::Avx2, Isa::Avx512]
                .into_iter()
                .filter(|i| i.available())
            {
                for threads in [1, 2, 3] {
                    let mut out = vec![f32::NAN; want.len()];
                    wg.forward(isa, &x, h, w, &mut out, &mut scratch, threads);
                    let worst = worst(&out, &want);
                    assert!(
                        worst < 2e-5 * scale.max(1.0),
                        "{cin}->{cout} k{k} s{s} {h}x{w} {act:?} {isa:?} {threads} threads: {worst} (scale {scale})"
                    );
                }
            }
        }
        let s2 = Conv2d {
            cin: 2,
            cout: 2,
            kernel: 3,
            stride: 2,
            padding: 1,
            weight: vec![0.0; 36],
            bias: vec![0.0; 2],
            activation: Activation::None,
        };
        assert!(WinogradConv::new(&s2).is_none(), "3 x 3 stride 2 is not taken");
    }
}
