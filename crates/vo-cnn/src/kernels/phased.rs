//! Direct convolution of one output row on the input's stride phases: AVX-512 vectorised over
//! output channels ([`row_channels_avx512`]: 6 pixels x 64 channels), AVX2 over pixels
//! ([`row_avx2`]: 16 pixels x 4 channels per pass). For layers with few input channels
//! (conv1: 6 x 7 x 7 = 294 multiply-adds per output), where im2col would spend longer
//! gathering a column than the GEMM spends on it.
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
    /// This block's weights, `[ci][ky][kx][block]`.
    pub weights: &'a [f32],
    /// This block's biases, zero past `cos` (as many as the kernel's block has channels).
    pub bias: &'a [f32],
    /// Output channels of this block that exist (the last block may have fewer).
    pub cos: usize,
    pub act: Activation,
    pub y: usize,
    pub ow: usize,
}

/// The portable twin of both kernels, the oracle their property tests hold them to: per
/// output, one fused multiply-add per tap from zero in the kernels' order (ci, ky, kx), then
/// the bias and the activation, so a kernel that keeps that order gives its bits. Writes
/// `out[c · plane_out + x]` for the block's `cos` channels and `ow` pixels; `block` is the
/// weights' channels per tap (`CO` or `CO_WIDE`).
pub fn row_portable(r: &Row<'_>, block: usize, out: &mut [f32], plane_out: usize) {
    let plane = r.ph * r.pw;
    for c in 0..r.cos {
        for x in 0..r.ow {
            let mut acc = 0.0f32;
            for ci in 0..r.cin {
                for ky in 0..r.k {
                    for kx in 0..r.k {
                        let at = ((ci * 2 + ky % 2) * 2 + kx % 2) * plane + (r.y + ky / 2) * r.pw + x + kx / 2;
                        let w = r.weights[((ci * r.k + ky) * r.k + kx) * block + c];
                        acc = w.mul_add(r.planes[at], acc);
                    }
                }
            }
            out[c * plane_out + x] = r.act.apply(acc + r.bias[c]);
        }
    }
}

/// Output channels per block of [`row_channels_avx512`]: four vectors of 16.
pub const CO_WIDE: usize = 64;

/// AVX-512, vectorised over output channels instead of pixels: 6 pixels x 4 vectors of 16
/// channels of accumulators, each step 4 aligned weight loads and 6 broadcast inputs for
/// 24 FMAs (a pixel-vector kernel needs 10 loads, two of them split across cache lines, for
/// 16: its best blocking, 2 x 16 pixels x 8 channels, took conv1 at 608 x 184 on one thread
/// 10.2-10.4 ms in the encoder against 9.1 for this one on an AVX-512 Xeon; 3 x 8, 4 x 4,
/// 4 x 6 and 1 x 8 were slower still). The row's pixels x channels go to `buf` and are transposed into the
/// channel planes 16 x 16 at a time, one channel vector's rows after another, with streaming
/// stores where whole aligned lines are written (the layer's output is megabytes, read by the
/// next layer only).
///
/// # Safety
/// AVX-512F; `r.planes` holds `cin · 4` planes of `ph x pw` with `pw ≥ (ow rounded up to
/// PX) + (k - 1) / 2` and `ph > y + (k - 1) / 2`; `r.weights` holds `cin · k · k · CO_WIDE`
/// floats starting on a 64-byte boundary; `out` is channel 0 of the block's plane at row
/// `r.y`, the planes `plane_out` floats apart, valid for `r.cos` of them; `buf` holds
/// [`channels_buf_len`]`(r.ow)` floats. The caller fences ([`super::fence`]) before others read the
/// output.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub unsafe fn row_channels_avx512(r: &Row<'_>, out: *mut f32, plane_out: usize, buf: &mut [f32]) {
    const P: usize = 6;
    const CV: usize = CO_WIDE / 16;
    assert!(buf.len() >= channels_buf_len(r.ow), "row buffer too short");
    assert!(r.bias.len() >= CO_WIDE, "a bias per channel of the block");
    let plane = r.ph * r.pw;
    // SAFETY: 16 floats each, inside the block's CO_WIDE (asserted).
    let bias: [__m512; CV] = std::array::from_fn(|v| unsafe { _mm512_loadu_ps(r.bias.as_ptr().add(16 * v)) });
    let mut x0 = 0;
    while x0 < r.ow {
        let mut acc = [[_mm512_setzero_ps(); CV]; P];
        for ci in 0..r.cin {
            for ky in 0..r.k {
                let row = ((ci * 2 + ky % 2) * 2) * plane + (r.y + ky / 2) * r.pw + x0;
                let taps = (ci * r.k + ky) * r.k;
                for kx in 0..r.k {
                    // SAFETY: the tap's inputs for pixels x0.. lie inside the plane (its rows
                    // reach PX past the output); its CO_WIDE weights inside the block's,
                    // aligned.
                    let x = unsafe { r.planes.as_ptr().add(row + (kx % 2) * plane + kx / 2) };
                    let w = unsafe { r.weights.as_ptr().add((taps + kx) * CO_WIDE) };
                    let wv: [__m512; CV] = std::array::from_fn(|v| unsafe { _mm512_load_ps(w.add(16 * v)) });
                    for (p, a) in acc.iter_mut().enumerate() {
                        let b = _mm512_set1_ps(unsafe { *x.add(p) });
                        for v in 0..CV {
                            a[v] = _mm512_fmadd_ps(wv[v], b, a[v]);
                        }
                    }
                }
            }
        }
        for (p, a) in acc.iter().enumerate() {
            for v in 0..CV {
                let y = super::avx512::activate(_mm512_add_ps(a[v], bias[v]), r.act);
                // SAFETY: pixel x0 + p < channels_buf_len's rows.
                unsafe { _mm512_storeu_ps(buf.as_mut_ptr().add((x0 + p) * CO_WIDE + 16 * v), y) };
            }
        }
        x0 += P;
    }
    for v in 0..CV.min(r.cos.div_ceil(16)) {
        for x0 in (0..r.ow).step_by(16) {
            let m = lanes(r.ow - x0);
            // SAFETY: rows x0..x0 + 16 of the buffer (its length rounds ow up to 16).
            let rows =
                std::array::from_fn(|i| unsafe { _mm512_loadu_ps(buf.as_ptr().add((x0 + i) * CO_WIDE + 16 * v)) });
            for (c, y) in transpose16(rows).iter().enumerate().take(r.cos - 16 * v) {
                // SAFETY: channel 16 v + c < cos, pixels x0.. under the mask: inside its row.
                unsafe {
                    let at = out.add((16 * v + c) * plane_out + x0);
                    if m == u16::MAX && (at as usize).is_multiple_of(64) {
                        _mm512_stream_ps(at, *y)
                    } else {
                        _mm512_mask_storeu_ps(at, m, *y)
                    }
                }
            }
        }
    }
}

/// Floats of [`row_channels_avx512`]'s row buffer for `ow` output pixels.
pub fn channels_buf_len(ow: usize) -> usize {
    (ow.div_ceil(16) * 16).max(ow.div_ceil(6) * 6) * CO_WIDE
}

/// Rows ↔ columns of a 16 x 16 block: element j of result i is element i of `r[j]`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn transpose16(r: [__m512; 16]) -> [__m512; 16] {
    // SAFETY (all intrinsics): only called from AVX-512F functions.
    unsafe {
        // Per 128-bit block b: t[2i] = (r2i[4b], r2i+1[4b], r2i[4b+1], r2i+1[4b+1]), t[2i+1]
        // the same for elements 2 and 3.
        let t: [__m512; 16] = std::array::from_fn(|k| {
            let (a, b) = (r[k & !1], r[k | 1]);
            if k % 2 == 0 {
                _mm512_unpacklo_ps(a, b)
            } else {
                _mm512_unpackhi_ps(a, b)
            }
        });
        // u[4i + e], block b: element 4b + e of rows 4i..4i + 4.
        let u: [__m512; 16] = std::array::from_fn(|k| {
            let (i, e) = (k / 4, k % 4);
            let (a, b) = (
                _mm512_castps_pd(t[4 * i + e / 2]),
                _mm512_castps_pd(t[4 * i + 2 + e / 2]),
            );
            _mm512_castpd_ps(if e % 2 == 0 {
                _mm512_unpacklo_pd(a, b)
            } else {
                _mm512_unpackhi_pd(a, b)
            })
        });
        // Result 4b + e: block b of u[e], u[4 + e], u[8 + e], u[12 + e].
        let mut o = [_mm512_setzero_ps(); 16];
        for e in 0..4 {
            let (a0, a1, a2, a3) = (u[e], u[4 + e], u[8 + e], u[12 + e]);
            let (v0, v1) = (
                _mm512_shuffle_f32x4::<0x44>(a0, a1),
                _mm512_shuffle_f32x4::<0xEE>(a0, a1),
            );
            let (v2, v3) = (
                _mm512_shuffle_f32x4::<0x44>(a2, a3),
                _mm512_shuffle_f32x4::<0xEE>(a2, a3),
            );
            o[e] = _mm512_shuffle_f32x4::<0x88>(v0, v2);
            o[4 + e] = _mm512_shuffle_f32x4::<0xDD>(v0, v2);
            o[8 + e] = _mm512_shuffle_f32x4::<0x88>(v1, v3);
            o[12 + e] = _mm512_shuffle_f32x4::<0xDD>(v1, v3);
        }
        o
    }
}

/// AVX2 + FMA: 16 output pixels (two vectors) x 4 channels per pass, two passes per block
/// (16 ymm registers hold no more accumulators than that and the loaded values).
///
/// # Safety
/// AVX2 + FMA; `r.planes` as for [`row_channels_avx512`]; `r.weights` holds `cin · k · k ·
/// CO` floats; `out[c]` is valid for `ow` floats, `c < r.cos`.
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
