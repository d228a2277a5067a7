//! The two transforms of one block of tiles: every channel's patches into the packed B layout
//! of the 36 GEMMs, and the 36 GEMM outputs back into output planes.

use super::{Geom, Kind, T, WinogradConv};
use crate::kernels::gemm::{b_index, b_len};
use crate::kernels::winograd::{self, OutLane, Patches};
use crate::kernels::{Isa, NR};
use vo_threads::Disjoint;

impl WinogradConv {
    /// The zero-padded plane of 3 x 3-problem channel `ck` (its phase, for space-to-depth).
    pub(super) fn pad_channel(&self, input: &[f32], g: &Geom, ck: usize, dst: &mut [f32]) {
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
    pub(super) fn corners(g: &Geom, p0: usize, n: usize) -> Vec<[u32; NR]> {
        (0..n.div_ceil(NR))
            .map(|q| {
                std::array::from_fn(|l| {
                    let p = p0 + (q * NR + l).min(n - 1);
                    ((p / g.tw) * 4 * g.wp + (p % g.tw) * 4) as u32
                })
            })
            .collect()
    }

    /// Input transform of channel `ck` (its padded plane, rows of `wp`) for the block's `n`
    /// tiles into `v` (its 36 packed Bs).
    pub(super) fn transform_in(
        &self,
        isa: Isa,
        (plane, wp): (&[f32], usize),
        (corners, n): (&[[u32; NR]], usize),
        ck: usize,
        v: &Disjoint<f32>,
    ) {
        let (row0, step, blen) = self.b_rows(ck, n);
        for (q, base) in corners.iter().enumerate() {
            let dst = v.ptr(row0 + q * step, (T - 1) * blen + NR);
            // SAFETY: a tile's patch starts at (4 ty, 4 tx) of the (4 th + 2) x (4 tw + 2)
            // plane; the rows of channel ck in the 36 packed Bs lie inside `v` (checked by
            // `ptr`) and are this thread's alone in the transform phase.
            unsafe { winograd::input16(isa, plane, wp, base, dst, blen) };
        }
    }

    /// Row ck of every panel of the block's packed Bs, `b_index(ck, q · NR) = row0 + q ·
    /// step`, and the length of one packed B.
    pub(super) fn b_rows(&self, ck: usize, n: usize) -> (usize, usize, usize) {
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
    pub(super) fn patches(&self, g: &Geom, p0: usize, n: usize) -> Vec<[Patches; 4]> {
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
    pub(super) fn transform_in_at(
        &self,
        input: &[f32],
        g: &Geom,
        patches: &[[Patches; 4]],
        ck: usize,
        n: usize,
        v: &Disjoint<f32>,
    ) {
        let (src, phase) = match self.kind {
            Kind::Plain => (ck * g.h * g.w, 0),
            Kind::SpaceToDepth => {
                let (ci, py, px) = (ck / 4, (ck / 2) % 2, ck % 2);
                (ci * g.h * g.w + py * g.w + px, 2 * py + px)
            }
        };
        let (row0, step, blen) = self.b_rows(ck, n);
        assert_eq!(input.len(), self.cin * g.h * g.w);
        for (q, p) in patches.iter().enumerate() {
            let dst = v.ptr(row0 + q * step, (T - 1) * blen + NR);
            // SAFETY: AVX-512 was detected (the caller's `isa`); the masks select elements of
            // channel ck's phase inside `input` (see `patches`); the rows of channel ck in the
            // 36 packed Bs lie inside `v` (checked) and are this thread's alone.
            unsafe { winograd::input16_at(input.as_ptr().add(src), &p[phase], dst, blen) };
        }
    }

    /// Where each panel's lanes write within an output channel (computed once per block).
    pub(super) fn out_lanes(g: &Geom, p0: usize, n: usize) -> Vec<[OutLane; NR]> {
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

    /// Output transform of output channel `co` for the block's `n` tiles into its plane
    /// `out` (rows of `pw`).
    pub(super) fn transform_out(
        &self,
        isa: Isa,
        m: &[f32],
        (lanes, n): (&[[OutLane; NR]], usize),
        co: usize,
        (out, pw): (*mut f32, usize),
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
                    (self.bias[co], self.act),
                    pw,
                    lanes,
                    out,
                )
            };
        }
    }
}
