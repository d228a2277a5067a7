//! conv1's phased row on AVX-512 ([`crate::kernels::phased`]).

use crate::kernels::phased::{CO_WIDE, Row, channels_buf_len};
use std::arch::x86_64::*;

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
/// [`channels_buf_len`]`(r.ow)` floats. The caller fences ([`crate::kernels::fence`]) before others read the
/// output.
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
                let y = super::activate(_mm512_add_ps(a[v], bias[v]), r.act);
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

/// Rows ↔ columns of a 16 x 16 block: element j of result i is element i of `r[j]`.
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

fn lanes(n: usize) -> __mmask16 {
    ((1u32 << n.min(16)) - 1) as __mmask16
}
