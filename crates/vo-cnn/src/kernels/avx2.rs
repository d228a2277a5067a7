//! AVX2 + FMA micro-kernel: 16 ymm registers hold 4 rows x 16 columns of accumulators, so an
//! 8-row panel is two passes, and a B panel of 16 columns is two ymm loads per k.

use super::gemm::{Activation, MR, NR, Tile};
use std::arch::x86_64::*;

#[target_feature(enable = "avx2,fma")]
pub(super) fn activate(v: __m256, act: Activation) -> __m256 {
    match act {
        Activation::None => v,
        Activation::Relu => _mm256_max_ps(v, _mm256_setzero_ps()),
        Activation::LeakyRelu(a) => {
            let keep = _mm256_cmp_ps::<_CMP_GE_OQ>(v, _mm256_setzero_ps());
            _mm256_blendv_ps(_mm256_mul_ps(v, _mm256_set1_ps(a)), v, keep)
        }
    }
}

/// Rows `r0..r0 + 4` against B panel `q`.
///
/// # Safety
/// AVX2 + FMA; as [`tile`].
#[target_feature(enable = "avx2,fma")]
unsafe fn quarter(t: &Tile<'_>, r0: usize, q: usize) {
    let cols = t.cols.saturating_sub(q * NR).min(NR);
    let rows = t.rows.saturating_sub(r0).min(4);
    if cols == 0 || rows == 0 {
        return;
    }
    let mut acc = [[_mm256_setzero_ps(); 2]; 4];
    let full = cols == NR;
    // Partial tiles go through a scratch row so that no load or store leaves C.
    let mut scratch = [[0.0f32; NR]; 4];
    if t.accumulate && full {
        for (r, v) in acc.iter_mut().enumerate().take(rows) {
            // SAFETY: row r0 + r < t.rows, 16 columns: inside C.
            let c = unsafe { t.c.add((r0 + r) * t.ldc + q * NR) };
            *v = unsafe { [_mm256_loadu_ps(c), _mm256_loadu_ps(c.add(8))] };
        }
    } else if t.accumulate {
        for (r, s) in scratch.iter_mut().enumerate().take(rows) {
            // SAFETY: row r0 + r < t.rows, `cols` columns: inside C.
            let c = unsafe { std::slice::from_raw_parts(t.c.add((r0 + r) * t.ldc + q * NR), cols) };
            s[..cols].copy_from_slice(c);
            // SAFETY: scratch rows are 16 floats.
            acc[r] = unsafe { [_mm256_loadu_ps(s.as_ptr()), _mm256_loadu_ps(s.as_ptr().add(8))] };
        }
    }
    let a = t.a.as_ptr();
    let b = t.b[q].as_ptr();
    for kk in 0..t.kc {
        // SAFETY: kk < kc: inside the panels.
        let (b0, b1) = unsafe { (_mm256_loadu_ps(b.add(kk * NR)), _mm256_loadu_ps(b.add(kk * NR + 8))) };
        for (r, row) in acc.iter_mut().enumerate() {
            // SAFETY: kk·MR + r0 + r < kc·MR.
            let av = _mm256_set1_ps(unsafe { *a.add(kk * MR + r0 + r) });
            row[0] = _mm256_fmadd_ps(av, b0, row[0]);
            row[1] = _mm256_fmadd_ps(av, b1, row[1]);
        }
    }
    for (r, row) in acc.iter().enumerate().take(rows) {
        let mut v = *row;
        if let Some((bias, act)) = t.epi {
            let bv = _mm256_set1_ps(bias[r0 + r]);
            v = [
                activate(_mm256_add_ps(v[0], bv), act),
                activate(_mm256_add_ps(v[1], bv), act),
            ];
        }
        if full {
            // SAFETY: row r0 + r < t.rows, 16 columns: inside C.
            let c = unsafe { t.c.add((r0 + r) * t.ldc + q * NR) };
            unsafe {
                _mm256_storeu_ps(c, v[0]);
                _mm256_storeu_ps(c.add(8), v[1]);
            }
            continue;
        }
        let s = &mut scratch[r];
        // SAFETY: scratch rows are 16 floats.
        unsafe {
            _mm256_storeu_ps(s.as_mut_ptr(), v[0]);
            _mm256_storeu_ps(s.as_mut_ptr().add(8), v[1]);
        }
        // SAFETY: as the load above.
        let c = unsafe { std::slice::from_raw_parts_mut(t.c.add((r0 + r) * t.ldc + q * NR), cols) };
        c.copy_from_slice(&s[..cols]);
    }
}

/// # Safety
/// AVX2 + FMA; `t.c` valid for `t.rows` rows of `t.cols` columns at stride `t.ldc`.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn tile(t: &Tile<'_>) {
    for q in 0..t.np {
        for r0 in [0, 4] {
            // SAFETY: the caller's contract.
            unsafe { quarter(t, r0, q) };
        }
    }
}
