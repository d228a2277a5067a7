//! The bf16 GEMM with `VDPBF16PS`: blocks of up to 4 rows x 32 columns of C in registers over
//! all of k, a row's pair broadcast against 16 columns' pairs per instruction. Column tails
//! are masked loads and stores (a zero mask touches no memory).

use super::{PackedA16, PackedB16};
use std::arch::x86_64::*;

/// Rows of C per block.
const ROWS: usize = 4;

/// The first `w` of 16 lanes.
fn mask(w: usize) -> __mmask16 {
    ((1u32 << w.min(16)) - 1) as __mmask16
}

/// 16 u32 as the 32 bf16 they hold.
fn bh(v: __m512i) -> __m512bh {
    // SAFETY: both are 64 bytes of plain bits.
    unsafe { std::mem::transmute::<__m512i, __m512bh>(v) }
}

/// `c = A · B`, row-major `m x n`.
///
/// # Safety
/// The CPU has AVX-512F and AVX512-BF16; `a.kp` pairs cover `b.k`, `c` is `m x n`.
#[target_feature(enable = "avx512f,avx512bf16")]
pub unsafe fn gemm(a: &PackedA16, b: &PackedB16, c: &mut [f32]) {
    let (m, n) = (a.m, b.n);
    for c0 in (0..n).step_by(32) {
        let w = (n - c0).min(32);
        let masks = [mask(w), mask(w.saturating_sub(16))];
        for r0 in (0..m).step_by(ROWS) {
            // SAFETY: as the caller promised; the block stays inside A, B and C.
            unsafe {
                match (m - r0).min(ROWS) {
                    4 => block::<4>(a, b, c, (r0, c0), masks),
                    3 => block::<3>(a, b, c, (r0, c0), masks),
                    2 => block::<2>(a, b, c, (r0, c0), masks),
                    _ => block::<1>(a, b, c, (r0, c0), masks),
                }
            }
        }
    }
}

/// Rows `r0 .. r0 + R`, columns `c0 ..` (up to 32, as `masks` say).
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn block<const R: usize>(
    a: &PackedA16,
    b: &PackedB16,
    c: &mut [f32],
    (r0, c0): (usize, usize),
    masks: [__mmask16; 2],
) {
    let (n, kp) = (b.n, a.kp);
    let mut acc = [[_mm512_setzero_ps(); 2]; R];
    let bp = b.pairs.as_ptr();
    for p in 0..kp {
        // SAFETY: lanes outside the masks are not read; the pointers are only formed
        // (wrapping), never dereferenced outside B.
        let (b0, b1) = unsafe {
            let at = bp.wrapping_add(p * n + c0);
            (
                _mm512_maskz_loadu_epi32(masks[0], at.cast()),
                _mm512_maskz_loadu_epi32(masks[1], at.wrapping_add(16).cast()),
            )
        };
        let (b0, b1) = (bh(b0), bh(b1));
        for (r, acc) in acc.iter_mut().enumerate() {
            let av = bh(_mm512_set1_epi32(a.pairs[(r0 + r) * kp + p] as i32));
            acc[0] = _mm512_dpbf16_ps(acc[0], av, b0);
            acc[1] = _mm512_dpbf16_ps(acc[1], av, b1);
        }
    }
    for (r, acc) in acc.iter().enumerate() {
        let out = c.as_mut_ptr().wrapping_add((r0 + r) * n + c0);
        // SAFETY: only the masked lanes, inside row r0 + r of C, are written.
        unsafe {
            _mm512_mask_storeu_ps(out, masks[0], acc[0]);
            _mm512_mask_storeu_ps(out.wrapping_add(16), masks[1], acc[1]);
        }
    }
}
