//! A layer's input as bf16 channel pairs on `s x s` phase planes, read by the GEMM in place
//! of an im2col matrix.
//!
//! With k ordered tap-major (`k = (ky·K + kx)·cin + ci`, channels in pairs), the pair row of
//! tap (ky, kx) and channel pair c, over output pixels, is one stretch of the plane of phase
//! (ky mod s, kx mod s) and pair c, shifted by (ky / s, kx / s): output pixel (oy, ox) is
//! counted `q = oy·wph + ox` on a grid as wide as the planes, so a tile of consecutive q
//! is a contiguous run of every row. The columns `ox >= ow` of that grid are computed and
//! dropped.

use crate::chw::ChwRef;
use crate::conv::Conv2d;
use crate::kernels::bf16::Bf16Kernel;
use crate::kernels::im2col::{Phase, Phases, phase_plane};

/// Where a layer's pairs lie: `s²` phases of `pairs` planes of `hph x wph`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Geometry {
    pub s: usize,
    pub pairs: usize,
    pub hph: usize,
    pub wph: usize,
    /// Output rows and columns.
    pub oh: usize,
    pub ow: usize,
}

impl Geometry {
    /// The planes of `conv` on an `h x w` input: im2col's phase planes ([`Phases`]: every
    /// tap of a kept column stays on its row), one row more so that the dropped columns stay
    /// inside.
    pub fn new(conv: &Conv2d, (h, w): (usize, usize)) -> Self {
        let (oh, ow) = conv.out_hw(h, w);
        let phases = Phases::new(conv.stride, conv.kernel, (oh, ow));
        Self {
            s: conv.stride,
            pairs: conv.cin.div_ceil(2),
            hph: phases.rows + 1,
            wph: phases.cols,
            oh,
            ow,
        }
    }

    pub fn plane(&self) -> usize {
        self.hph * self.wph
    }

    pub fn len(&self) -> usize {
        self.s * self.s * self.pairs * self.plane()
    }

    /// Output pixels on the planes' grid (`oh x wph`): the GEMM's columns.
    pub fn columns(&self) -> usize {
        self.oh * self.wph
    }

    /// Where pair row `p = tap · pairs + c` starts, for each p, in tap-major order.
    pub fn rows(&self, kernel: usize) -> Vec<usize> {
        let s = self.s;
        (0..kernel * kernel)
            .flat_map(|t| (0..self.pairs).map(move |c| (t / kernel, t % kernel, c)))
            .map(|(ky, kx, c)| {
                let phase = (ky % s) * s + kx % s;
                (phase * self.pairs + c) * self.plane() + (ky / s) * self.wph + kx / s
            })
            .collect()
    }
}

/// The weights as `cout x (K² · 2 pairs)`, tap-major: the order [`Geometry::rows`] reads B in
/// (an odd channel count gets a zero channel).
pub(super) fn tap_major(conv: &Conv2d) -> Vec<f32> {
    let (k2, cin2) = (conv.kernel * conv.kernel, conv.cin.div_ceil(2) * 2);
    let mut a = vec![0.0; conv.cout * k2 * cin2];
    for (co, row) in a.chunks_exact_mut(k2 * cin2).enumerate() {
        for ci in 0..conv.cin {
            for t in 0..k2 {
                row[t * cin2 + ci] = conv.weight[(co * conv.cin + ci) * k2 + t];
            }
        }
    }
    a
}

/// Fills `out` (`g.len()`) with `x`'s pairs: phase (a, b), pair c, at (i, j) holds channels
/// 2c and 2c + 1 of the padded input at (s·i + a, s·j + b), zero outside the input. Items of
/// one plane row each, on `threads` threads.
pub(super) fn fill(kernel: Bf16Kernel, x: ChwRef<'_>, pad: usize, g: Geometry, out: &mut [u32], threads: usize) {
    assert_eq!(out.len(), g.len(), "the planes' length");
    let rows = g.s * g.s * g.pairs * g.hph;
    let next = vo_threads::Items::new();
    let o = vo_threads::Disjoint::new(out);
    vo_threads::run(threads.clamp(1, rows), &|_| {
        let (mut even, mut odd) = (vec![0.0f32; g.wph], vec![0.0f32; g.wph]);
        next.each(rows, 4, |r| {
            let (i, c, phase) = (r % g.hph, (r / g.hph) % g.pairs, r / (g.hph * g.pairs));
            let (a, b) = (phase / g.s, phase % g.s);
            gather(x, 2 * c, (g.s * i + a, b), pad, g.s, &mut even);
            gather(x, 2 * c + 1, (g.s * i + a, b), pad, g.s, &mut odd);
            // SAFETY: row r of the planes is this item's alone.
            kernel.pairs(&even, &odd, unsafe { o.slice_mut(r * g.wph, g.wph) });
        });
    });
}

/// `dst[j]` = channel `ci` of the input padded by `pad`, at padded row `py`, column
/// `s·j + b` (one row of im2col's phase plane); zero for a channel past the last.
fn gather(x: ChwRef<'_>, ci: usize, (py, b): (usize, usize), pad: usize, s: usize, dst: &mut [f32]) {
    if ci >= x.c() {
        dst.fill(0.0);
        return;
    }
    phase_plane(x, ci, Phase { s, pad, py, px: b }, dst.len(), dst);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::Activation;

    fn conv(cin: usize, kernel: usize, stride: usize, padding: usize) -> Conv2d {
        Conv2d {
            cin,
            cout: 2,
            kernel,
            stride,
            padding,
            weight: (0..2 * cin * kernel * kernel).map(|i| i as f32).collect(),
            bias: vec![0.0; 2],
            activation: Activation::None,
        }
    }

    /// Every tap of every kept output pixel reads, through its pair row, the padded input
    /// value im2col would give it (integers, so bf16 holds them exactly).
    #[test]
    fn pair_rows_read_what_im2col_reads() {
        for (cin, k, s, pad, h, w) in [
            (3, 3, 1, 1, 5, 7),
            (6, 7, 2, 3, 11, 9),
            (4, 5, 2, 2, 8, 8),
            (2, 3, 2, 1, 6, 5),
        ] {
            let c = conv(cin, k, s, pad);
            let x: Vec<f32> = (0..cin * h * w).map(|i| (i % 251) as f32 + 1.0).collect();
            let x = ChwRef::new(&x, cin, h, w);
            let g = Geometry::new(&c, (h, w));
            let mut planes = vec![0; g.len()];
            fill(Bf16Kernel::Reference, x, pad, g, &mut planes, 2);
            let rows = g.rows(k);
            let (oh, ow) = c.out_hw(h, w);
            let mut col = vec![0.0; oh * ow];
            for (p, &at) in rows.iter().enumerate() {
                let (t, pc) = (p / g.pairs, p % g.pairs);
                for half in 0..2 {
                    let ci = 2 * pc + half;
                    if ci >= cin {
                        continue;
                    }
                    c.im2col_row(x, ow, ci * k * k + t, 0, &mut col);
                    for oy in 0..oh {
                        for ox in 0..ow {
                            let v = planes[at + oy * g.wph + ox] >> (16 * half) & 0xffff;
                            let want = crate::kernels::bf16::round(col[oy * ow + ox]) as u32;
                            assert_eq!(v, want, "k {k} s {s}: tap {t} channel {ci} at ({oy}, {ox})");
                        }
                    }
                }
            }
            assert!(
                rows.iter().all(|r| r + g.columns() <= planes.len()),
                "every row's columns in the planes"
            );
        }
    }

    #[test]
    fn weights_go_tap_major() {
        let c = conv(3, 3, 1, 1);
        let a = tap_major(&c);
        assert_eq!(a.len(), 2 * 9 * 4);
        // Output 1, channel 2, tap 5: weight[(1·3 + 2)·9 + 5], at tap 5 · 4 + 2.
        assert_eq!(a[36 + 5 * 4 + 2], ((3 + 2) * 9 + 5) as f32);
        assert_eq!(a[36 + 5 * 4 + 3], 0.0, "the zero channel");
    }
}
