//! Direct convolution of one output row on the input's stride phases, AVX-512 (and AVX2,
//! [`row_avx2`]): 32 output pixels (two vectors) x 8 output channels of accumulators, each step one load of each pixel
//! vector and 8 broadcast weights (other blockings measured slower, see [`row_avx512`]). For layers with few input channels (conv1: 6 x 7 x 7 = 294
//! multiply-adds per output), where im2col would spend longer gathering a column than the GEMM
//! spends on it.
//!
//! The phases: a stride-2 convolution reads padded input `(2y + ky, 2x + kx)`, which is row
//! `y + ky/2`, column `x + kx/2` of the phase plane `(ky % 2, kx % 2)`: contiguous in `x`.

use super::Activation;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Output channels per block.
pub const CO: usize = 8;
/// The planes' margin past a row's last output: up to four 16-lane vectors per step.
pub const PX: usize = 64;

/// One row of one output-channel block.
pub struct Row<'a> {
    /// Phase planes `[ci][py][px]`, each `ph x pw`, zero outside the input.
    pub planes: &'a [f32],
    pub ph: usize,
    pub pw: usize,
    pub cin: usize,
    pub k: usize,
    /// This block's weights, `[ci][ky][kx][CO]`.
    pub weights: &'a [f32],
    pub bias: [f32; CO],
    /// Output channels of this block that exist (the last block may have fewer).
    pub cos: usize,
    pub act: Activation,
    pub y: usize,
    pub ow: usize,
}

/// # Safety
/// AVX-512F; `r.weights` holds `cin · k · k · CO` floats; `r.planes` holds `cin · 4` planes of `ph x pw` with `pw ≥ ow rounded up to PX
/// + (k - 1) / 2` and `ph > y + (k - 1) / 2`; `out[c]` is valid for `ow` floats, `c < r.cos`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub unsafe fn row_avx512(r: &Row<'_>, out: [*mut f32; CO]) {
    // Measured on conv1 (608 x 184, one thread): 2 x 8 10.6 ms, 3 x 8 11.5, 4 x 4 12.1,
    // 4 x 6 14.4, 1 x 8 14.5 (im2col + packed GEMM: 11.8).
    unsafe { row_part::<2, CO>(r, out, 0) }
}

/// `V` pixel vectors x `C` channels from channel `c0` of the block.
///
/// # Safety
/// As [`row_avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn row_part<const V: usize, const C: usize>(r: &Row<'_>, out: [*mut f32; CO], c0: usize) {
    let plane = r.ph * r.pw;
    let mut x0 = 0;
    while x0 < r.ow {
        let mut acc = [[_mm512_setzero_ps(); V]; C];
        for ci in 0..r.cin {
            for ky in 0..r.k {
                for kx in 0..r.k {
                    let p = ((ci * 2 + ky % 2) * 2 + kx % 2) * plane + (r.y + ky / 2) * r.pw + x0 + kx / 2;
                    let w = ((ci * r.k + ky) * r.k + kx) * CO;
                    // SAFETY: p + PX ≤ the plane's end (see the function's contract); tap
                    // (ci, ky, kx)'s CO weights lie inside the block's.
                    let base = unsafe { r.planes.as_ptr().add(p) };
                    let v: [__m512; V] = std::array::from_fn(|q| unsafe { _mm512_loadu_ps(base.add(16 * q)) });
                    let wp = unsafe { r.weights.as_ptr().add(w + c0) };
                    for (c, a) in acc.iter_mut().enumerate() {
                        let b = _mm512_set1_ps(unsafe { *wp.add(c) });
                        for q in 0..V {
                            a[q] = _mm512_fmadd_ps(v[q], b, a[q]);
                        }
                    }
                }
            }
        }
        let n = (r.ow - x0).min(16 * V);
        let masks: [__mmask16; V] = std::array::from_fn(|q| lanes(n.saturating_sub(16 * q)));
        for (c, a) in acc.iter().enumerate() {
            if c0 + c >= r.cos {
                break;
            }
            let b = _mm512_set1_ps(r.bias[c0 + c]);
            for (q, v) in a.iter().enumerate() {
                let y = activate(_mm512_add_ps(*v, b), r.act);
                // SAFETY: the mask keeps the store inside this channel's row of `ow`.
                unsafe { _mm512_mask_storeu_ps(out[c0 + c].add(x0 + 16 * q), masks[q], y) };
            }
        }
        x0 += 16 * V;
    }
}

/// AVX2 + FMA: 16 output pixels (two vectors) x 4 channels per pass, two passes per block
/// (16 ymm registers hold no more accumulators than that and the loaded values).
///
/// # Safety
/// AVX2 + FMA; as [`row_avx512`].
#[cfg(target_arch = "x86_64")]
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
#[cfg(target_arch = "x86_64")]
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
                let y = crate::kernels::avx2::activate(_mm256_add_ps(*v, b), r.act);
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
#[cfg(target_arch = "x86_64")]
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

#[cfg(target_arch = "x86_64")]
fn lanes(n: usize) -> __mmask16 {
    ((1u32 << n.min(16)) - 1) as __mmask16
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn activate(v: __m512, act: Activation) -> __m512 {
    match act {
        Activation::None => v,
        Activation::Relu => _mm512_max_ps(v, _mm512_setzero_ps()),
        Activation::LeakyRelu(a) => {
            let keep = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, _mm512_setzero_ps());
            _mm512_mask_blend_ps(keep, _mm512_mul_ps(v, _mm512_set1_ps(a)), v)
        }
    }
}
