//! im2col straight into the packed B layout of [`super::gemm`]: for one row of the column
//! matrix (input channel, ky, kx), the values of 16 output pixels (one panel), zero where the
//! kernel reaches into the padding. AVX-512 gathers the 16 values with a bounds mask; the
//! portable version is the oracle.

// Lanes are addressed by position (the same l in three arrays).
#![allow(clippy::needless_range_loop)]

use super::{Isa, NR};

/// The output pixels of one panel: each lane's top-left input position (`oy · s − pad`,
/// `ox · s − pad`), or a lane with no pixel.
#[derive(Clone, Copy, Debug)]
pub struct PanelPixels {
    pub iy: [i32; NR],
    pub ix: [i32; NR],
    /// Lanes holding a pixel (the last panel of a layer may be partial).
    pub valid: u16,
}

impl PanelPixels {
    /// Pixels `p0..p0 + 16` (those below `n`) of an output `ow` wide.
    pub fn new(p0: usize, n: usize, ow: usize, stride: usize, pad: usize) -> Self {
        let mut valid = 0u16;
        let (mut iy, mut ix) = ([0i32; NR], [0i32; NR]);
        for l in 0..NR {
            let p = p0 + l;
            if p < n {
                valid |= 1 << l;
                iy[l] = ((p / ow) * stride) as i32 - pad as i32;
                ix[l] = ((p % ow) * stride) as i32 - pad as i32;
            }
        }
        Self { iy, ix, valid }
    }
}

/// `dst[l] = plane[(iy[l] + ky) · w + ix[l] + kx]`, or 0 outside the `h x w` plane.
#[allow(clippy::too_many_arguments)]
pub fn gather_row(
    isa: Isa,
    plane: &[f32],
    h: usize,
    w: usize,
    px: &PanelPixels,
    ky: usize,
    kx: usize,
    dst: &mut [f32; NR],
) {
    assert!(plane.len() >= h * w);
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: AVX-512 is present; every lane read is masked to inside the plane.
        return unsafe { avx512::gather_row(plane.as_ptr(), h, w, px, ky, kx, dst) };
    }
    let _ = isa;
    for l in 0..NR {
        let (y, x) = (px.iy[l] + ky as i32, px.ix[l] + kx as i32);
        let inside = px.valid & (1 << l) != 0 && y >= 0 && x >= 0 && (y as usize) < h && (x as usize) < w;
        dst[l] = if inside {
            plane[y as usize * w + x as usize]
        } else {
            0.0
        };
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{NR, PanelPixels};
    use std::arch::x86_64::*;

    /// # Safety
    /// AVX-512F; `plane` holds `h · w` floats.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gather_row(
        plane: *const f32,
        h: usize,
        w: usize,
        px: &PanelPixels,
        ky: usize,
        kx: usize,
        dst: &mut [f32; NR],
    ) {
        // SAFETY: 16 i32 lanes each.
        let (iy, ix) = unsafe {
            (
                _mm512_loadu_si512(px.iy.as_ptr().cast()),
                _mm512_loadu_si512(px.ix.as_ptr().cast()),
            )
        };
        let y = _mm512_add_epi32(iy, _mm512_set1_epi32(ky as i32));
        let x = _mm512_add_epi32(ix, _mm512_set1_epi32(kx as i32));
        let zero = _mm512_setzero_si512();
        let inside = px.valid
            & _mm512_cmpge_epi32_mask(y, zero)
            & _mm512_cmplt_epi32_mask(y, _mm512_set1_epi32(h as i32))
            & _mm512_cmpge_epi32_mask(x, zero)
            & _mm512_cmplt_epi32_mask(x, _mm512_set1_epi32(w as i32));
        let idx = _mm512_add_epi32(_mm512_mullo_epi32(y, _mm512_set1_epi32(w as i32)), x);
        // SAFETY: only lanes inside the plane are read.
        let v = unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), inside, idx, plane) };
        // SAFETY: dst is 16 floats.
        unsafe { _mm512_storeu_ps(dst.as_mut_ptr(), v) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gather_equals_the_portable_rows_at_every_border() {
        let (h, w) = (7, 11);
        let plane: Vec<f32> = (0..h * w).map(|i| i as f32 + 1.0).collect();
        for (stride, pad, ow) in [(2, 3, 6), (1, 1, 11), (2, 1, 6)] {
            let n = 35;
            for p0 in [0, 16, 32] {
                let px = PanelPixels::new(p0, n, ow, stride, pad);
                for (ky, kx) in [(0, 0), (2, 5), (6, 6), (1, 0)] {
                    let (mut a, mut b) = ([9.0; NR], [9.0; NR]);
                    gather_row(Isa::Generic, &plane, h, w, &px, ky, kx, &mut a);
                    gather_row(Isa::detected(), &plane, h, w, &px, ky, kx, &mut b);
                    assert_eq!(a, b, "stride {stride} pad {pad} p0 {p0} ky {ky} kx {kx}");
                }
            }
        }
    }
}
