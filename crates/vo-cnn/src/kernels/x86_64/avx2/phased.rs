//! conv1's phased row on AVX2 + FMA ([`crate::kernels::phased`]).

use crate::kernels::phased::{CO, Row};
use std::arch::x86_64::*;

/// AVX2 + FMA: 16 output pixels (two vectors) x 4 channels per pass, two passes per block
/// (16 ymm registers hold no more accumulators than that and the loaded values).
///
/// # Safety
/// AVX2 + FMA; `r.planes` as for [`row_channels_avx512`](crate::kernels::phased::row_channels_avx512); `r.weights` holds `cin · k · k ·
/// CO` floats; `out[c]` is valid for `ow` floats, `c < r.cos`.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn row_avx2(r: &Row<'_>, out: [*mut f32; CO]) {
    // SAFETY: the caller's contract, for both halves of the block.
    unsafe {
        row_part_avx2::<2, 4>(r, out, 0);
        row_part_avx2::<2, 4>(r, out, 4);
    }
}

/// `V` pixel vectors of 8 x `C` channels from channel `c0` of the block.
///
/// # Safety
/// As [`row_avx2`].
#[target_feature(enable = "avx2,fma")]
unsafe fn row_part_avx2<const V: usize, const C: usize>(r: &Row<'_>, out: [*mut f32; CO], c0: usize) {
    if c0 >= r.cos {
        return;
    }
    let plane = r.ph * r.pw;
    let mut x0 = 0;
    while x0 < r.ow {
        let mut acc = [[_mm256_setzero_ps(); V]; C];
        for ci in 0..r.cin {
            for ky in 0..r.k {
                for kx in 0..r.k {
                    let p = ((ci * 2 + ky % 2) * 2 + kx % 2) * plane + (r.y + ky / 2) * r.pw + x0 + kx / 2;
                    let w = ((ci * r.k + ky) * r.k + kx) * CO;
                    // SAFETY: as in `row_part`: p + PX ≤ the plane's end; the tap's weights
                    // lie inside the block's.
                    let base = unsafe { r.planes.as_ptr().add(p) };
                    let v: [__m256; V] = std::array::from_fn(|q| unsafe { _mm256_loadu_ps(base.add(8 * q)) });
                    let wp = unsafe { r.weights.as_ptr().add(w + c0) };
                    for (c, a) in acc.iter_mut().enumerate() {
                        let b = _mm256_set1_ps(unsafe { *wp.add(c) });
                        for q in 0..V {
                            a[q] = _mm256_fmadd_ps(v[q], b, a[q]);
                        }
                    }
                }
            }
        }
        let n = (r.ow - x0).min(8 * V);
        for (c, a) in acc.iter().enumerate() {
            if c0 + c >= r.cos {
                break;
            }
            let b = _mm256_set1_ps(r.bias[c0 + c]);
            for (q, v) in a.iter().enumerate() {
                let y = super::activate(_mm256_add_ps(*v, b), r.act);
                let valid = n.saturating_sub(8 * q).min(8);
                // SAFETY: only the `valid` lanes inside this channel's row of `ow` are stored.
                unsafe { store_first(out[c0 + c].add(x0 + 8 * q), y, valid) };
            }
        }
        x0 += 8 * V;
    }
}

/// The first `n` (≤ 8) lanes of `y` to `dst`.
///
/// # Safety
/// AVX2; `dst` valid for `n` floats.
#[target_feature(enable = "avx2")]
unsafe fn store_first(dst: *mut f32, y: __m256, n: usize) {
    if n == 8 {
        // SAFETY: 8 floats.
        return unsafe { _mm256_storeu_ps(dst, y) };
    }
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), lane);
    // SAFETY: the mask stores lanes < n only.
    unsafe { _mm256_maskstore_ps(dst, mask, y) }
}
