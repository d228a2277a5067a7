//! im2col straight into the packed B layout of [`super::gemm`](mod@super::gemm), from the input split into its
//! stride phases ([`phase_plane`]): there the tap (ky, kx) of output pixel (oy, ox) is plane
//! (ky % s, kx % s) at (oy + ky / s, ox + kx / s), with the padding already in the planes, so
//! the pixels of one output row are consecutive floats and a panel's row of the column matrix
//! is one to three plain copies ([`PanelRuns`]) — no per-lane index or bounds test.

use super::NR;
use crate::chw::ChwRef;

/// One stride phase of a channel: plane (py, px) of the input padded by `pad` and split by
/// stride `s`.
#[derive(Clone, Copy, Debug)]
pub struct Phase {
    pub s: usize,
    pub pad: usize,
    pub py: usize,
    pub px: usize,
}

/// Phase `(py, px)` of channel `ci` of `x` (`h x w` planes):
/// `plane[r][c] = x[ci][s·r + py − pad][s·c + px − pad]`, zero outside; `plane` has rows of
/// `cols` floats.
pub fn phase_plane(x: ChwRef<'_>, ci: usize, phase: Phase, cols: usize, plane: &mut [f32]) {
    let Phase { s, pad, py, px } = phase;
    let (src, h, w) = (x.plane(ci), x.h(), x.w());
    assert!(s > 0 && cols > 0);
    // Columns c whose s·c + px − pad lies in 0..w: c0..c1.
    let c0 = pad.saturating_sub(px).div_ceil(s).min(cols);
    let c1 = (w + pad).saturating_sub(px).div_ceil(s).clamp(c0, cols);
    for (r, row) in plane.chunks_exact_mut(cols).enumerate() {
        let Some(iy) = (s * r + py).checked_sub(pad).filter(|iy| *iy < h) else {
            row.fill(0.0);
            continue;
        };
        let line = &src[iy * w..(iy + 1) * w];
        row[..c0].fill(0.0);
        let first = (s * c0 + px).saturating_sub(pad).min(w);
        strided_copy(&line[first..], s, &mut row[c0..c1]);
        row[c1..].fill(0.0);
    }
}

/// `dst[i] = src[s · i]` for every `i` of `dst` (`src` long enough, the last element may be
/// its last). Stride 2, the common case, as pairs: the compiler vectorises that loop (a
/// `step_by` one stays scalar).
pub fn strided_copy(src: &[f32], s: usize, dst: &mut [f32]) {
    match s {
        1 => dst.copy_from_slice(&src[..dst.len()]),
        2 => {
            // The pairs that lie wholly inside src; a last element without its partner after.
            let pairs = dst.len().min(src.len() / 2);
            for (d, p) in dst[..pairs].iter_mut().zip(src.chunks_exact(2)) {
                *d = p[0];
            }
            for (i, d) in dst.iter_mut().enumerate().skip(pairs) {
                *d = src[2 * i];
            }
        }
        _ => {
            for (d, v) in dst.iter_mut().zip(src.iter().step_by(s)) {
                *d = *v;
            }
        }
    }
}

/// The shape of the phase planes a layer's im2col reads: every tap of every output pixel
/// lies inside them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phases {
    pub stride: usize,
    pub kernel: usize,
    pub rows: usize,
    pub cols: usize,
}

impl Phases {
    pub fn new(stride: usize, kernel: usize, (oh, ow): (usize, usize)) -> Self {
        let reach = (kernel - 1) / stride;
        Self {
            stride,
            kernel,
            rows: oh + reach,
            cols: ow + reach,
        }
    }

    /// Planes per input channel.
    pub fn per_channel(&self) -> usize {
        self.stride * self.stride
    }

    pub fn plane_len(&self) -> usize {
        self.rows * self.cols
    }

    /// Where the column-matrix row `r` = (ci, ky, kx) starts: its pixel (oy, ox) is at this
    /// plus `oy · cols + ox`.
    pub fn row_base(&self, r: usize) -> usize {
        let (s, k) = (self.stride, self.kernel);
        let (ci, ky, kx) = (r / (k * k), (r / k) % k, r % k);
        ((ci * s + ky % s) * s + kx % s) * self.plane_len() + (ky / s) * self.cols + kx / s
    }
}

/// One run of consecutive pixels of a panel: lanes `lane..lane + len` read `len` consecutive
/// floats from `off` past a row's base.
#[derive(Clone, Copy, Debug, Default)]
struct Run {
    lane: u8,
    len: u8,
    off: u32,
}

/// The output pixels of one panel as runs within output rows.
#[derive(Clone, Copy, Debug)]
pub struct PanelRuns {
    runs: [Run; NR],
    count: usize,
    /// Lanes holding a pixel (the last panel of a layer may be partial).
    valid: usize,
}

impl PanelRuns {
    /// Pixels `p0..p0 + 16` (those below `n`) of an output `ow` wide, read from planes of
    /// `cols` columns.
    pub fn new(p0: usize, n: usize, ow: usize, cols: usize) -> Self {
        let valid = n.saturating_sub(p0).min(NR);
        let mut runs = [Run::default(); NR];
        let mut count = 0;
        let mut lane = 0;
        while lane < valid {
            let p = p0 + lane;
            let (oy, ox) = (p / ow, p % ow);
            let len = (ow - ox).min(valid - lane);
            let off = (oy * cols + ox) as u32;
            runs[count] = Run {
                lane: lane as u8,
                len: len as u8,
                off,
            };
            count += 1;
            lane += len;
        }
        Self { runs, count, valid }
    }

    /// `dst[l]` = pixel l of this panel in `src` (a row's planes from its base), 0 past the
    /// valid lanes.
    #[inline]
    pub fn copy(&self, src: &[f32], dst: &mut [f32; NR]) {
        if self.count == 1 && self.valid == NR {
            let off = self.runs[0].off as usize;
            dst.copy_from_slice(&src[off..off + NR]);
            return;
        }
        for r in &self.runs[..self.count] {
            let (lane, len, off) = (r.lane as usize, r.len as usize, r.off as usize);
            dst[lane..lane + len].copy_from_slice(&src[off..off + len]);
        }
        dst[self.valid..].fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every stride, `src` of odd and even length, `dst` reaching `src`'s last element or not.
    #[test]
    fn strided_copy_takes_every_s_th() {
        let src: Vec<f32> = (0..23).map(|i| i as f32).collect();
        for s in 1..4 {
            for len in [0usize, 1, 5, 23] {
                // n taken: the last, s · (n - 1), inside src.
                for n in (0..=len.div_ceil(s)).filter(|&n| n == 0 || s * (n - 1) < len) {
                    let mut dst = vec![-1.0; n];
                    strided_copy(&src[..len], s, &mut dst);
                    let want: Vec<f32> = (0..n).map(|i| src[s * i]).collect();
                    assert_eq!(dst, want, "stride {s}, {len} floats, {n} taken");
                }
            }
        }
    }

    /// Every row of every panel against the definition: input (oy·s + ky − pad, ox·s + kx −
    /// pad), zero outside, for strides 1-3, paddings and widths under and over a panel.
    #[test]
    fn panel_rows_equal_the_definition() {
        for (s, k, pad, h, w) in [
            (2, 3, 1, 7, 11),
            (1, 3, 1, 5, 4),
            (2, 5, 2, 9, 40),
            (3, 3, 0, 10, 8),
            (1, 1, 0, 3, 3),
        ] {
            let cin = 2;
            let input: Vec<f32> = (0..cin * h * w).map(|i| i as f32 + 1.0).collect();
            let (oh, ow) = ((h + 2 * pad - k) / s + 1, (w + 2 * pad - k) / s + 1);
            let ph = Phases::new(s, k, (oh, ow));
            let mut planes = vec![f32::NAN; cin * ph.per_channel() * ph.plane_len()];
            let x = ChwRef::new(&input, cin, h, w);
            for (i, plane) in planes.chunks_exact_mut(ph.plane_len()).enumerate() {
                let (ci, py, px) = (i / (s * s), (i / s) % s, i % s);
                phase_plane(x, ci, Phase { s, pad, py, px }, ph.cols, plane);
            }
            let n = oh * ow;
            for p0 in (0..n).step_by(NR) {
                let runs = PanelRuns::new(p0, n, ow, ph.cols);
                for r in 0..cin * k * k {
                    let (ci, ky, kx) = (r / (k * k), (r / k) % k, r % k);
                    let mut got = [9.0; NR];
                    runs.copy(&planes[ph.row_base(r)..], &mut got);
                    for (l, g) in got.iter().enumerate() {
                        let p = p0 + l;
                        let want = if p >= n {
                            0.0
                        } else {
                            let (y, x) = (
                                ((p / ow) * s + ky) as isize - pad as isize,
                                ((p % ow) * s + kx) as isize - pad as isize,
                            );
                            let inside = y >= 0 && x >= 0 && (y as usize) < h && (x as usize) < w;
                            if inside {
                                input[ci * h * w + y as usize * w + x as usize]
                            } else {
                                0.0
                            }
                        };
                        assert_eq!(*g, want, "s{s} k{k} pad{pad} {h}x{w} p0 {p0} row {r} lane {l}");
                    }
                }
            }
        }
    }
}
