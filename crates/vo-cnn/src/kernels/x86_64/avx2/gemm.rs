//! AVX2 + FMA micro-kernels: an 8-row A panel is computed in passes of a few rows whose
//! accumulators fill most of the 16 ymm registers.

use super::activate;
use crate::kernels::gemm::{MR, NR, Tile};
use std::arch::x86_64::*;

/// Rows `r0..r0 + R` against the `V` column vectors (8 columns each) from vector `g0` of
/// the tile (vector g is half `g % 2` of B panel `g / 2`). A partial tile goes through a
/// scratch copy of its part of C, so that no load or store leaves C.
///
/// # Safety
/// AVX2 + FMA; as [`tile`]; `R ≤ 4`, `V ≤ 6`, `g0 + V ≤ 2 · t.np`.
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel<const R: usize, const V: usize>(t: &Tile<'_>, r0: usize, g0: usize) {
    let cols = t.cols.saturating_sub(g0 * 8).min(V * 8);
    let rows = t.rows.saturating_sub(r0).min(R);
    if cols == 0 || rows == 0 {
        return;
    }
    // SAFETY: row r0, column g0·8 lies inside C (rows and cols are not zero).
    let c = unsafe { t.c.add(r0 * t.ldc + g0 * 8) };
    if rows == R && cols == V * 8 {
        // SAFETY: the whole R x 8V block lies inside C.
        return unsafe { kernel_at::<R, V>(t, r0, g0, c, t.ldc) };
    }
    let mut scratch = [[0.0f32; 48]; 4];
    for (r, s) in scratch.iter_mut().enumerate().take(rows) {
        // SAFETY: row r0 + r < t.rows, `cols` columns: inside C.
        s[..cols].copy_from_slice(unsafe { std::slice::from_raw_parts(c.add(r * t.ldc), cols) });
    }
    // SAFETY: the scratch holds 4 rows of 48 floats.
    unsafe { kernel_at::<R, V>(t, r0, g0, scratch.as_mut_ptr().cast(), 48) };
    for (r, s) in scratch.iter().enumerate().take(rows) {
        // SAFETY: as the copy above.
        unsafe { std::slice::from_raw_parts_mut(c.add(r * t.ldc), cols) }.copy_from_slice(&s[..cols]);
    }
}

/// The `R x V` accumulators in registers over the tile's k's, read from (when accumulating)
/// and written to `c` at row stride `ldc`.
///
/// # Safety
/// As [`kernel`]; `c` valid for R rows of 8V floats at stride `ldc`.
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_at<const R: usize, const V: usize>(t: &Tile<'_>, r0: usize, g0: usize, c: *mut f32, ldc: usize) {
    let mut acc = [[_mm256_setzero_ps(); V]; R];
    if t.accumulate {
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, x) in row.iter_mut().enumerate() {
                // SAFETY: the caller's contract.
                *x = unsafe { _mm256_loadu_ps(c.add(r * ldc + v * 8)) };
            }
        }
    }
    let a = t.a.as_ptr();
    // SAFETY: vector g lies in panel g / 2 (the caller's bound on g0 + V).
    let b: [*const f32; V] = std::array::from_fn(|v| unsafe { t.b[(g0 + v) / 2].as_ptr().add((g0 + v) % 2 * 8) });
    // Rows past the panel's last read its last row (computed, never stored).
    let ar: [usize; R] = std::array::from_fn(|r| (r0 + r).min(MR - 1));
    for kk in 0..t.kc {
        // The R broadcasts stay in registers and each B vector is loaded for its R FMAs:
        // R x V accumulators + R + 1 registers.
        // SAFETY: kk·MR + ar[r] < kc·MR.
        let av: [__m256; R] = std::array::from_fn(|r| _mm256_set1_ps(unsafe { *a.add(kk * MR + ar[r]) }));
        for (v, bp) in b.iter().enumerate() {
            // SAFETY: kk < kc: inside the panel.
            let bq = unsafe { _mm256_loadu_ps(bp.add(kk * NR)) };
            for (row, ar) in acc.iter_mut().zip(&av) {
                row[v] = _mm256_fmadd_ps(*ar, bq, row[v]);
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        for (v, x) in row.iter().enumerate() {
            let mut x = *x;
            if let Some((bias, act)) = t.epi {
                // Rows past the valid ones (never stored) take the last valid row's bias.
                x = activate(
                    _mm256_add_ps(x, _mm256_set1_ps(bias[(r0 + r).min(bias.len() - 1)])),
                    act,
                );
            }
            // SAFETY: the caller's contract.
            unsafe { _mm256_storeu_ps(c.add(r * ldc + v * 8), x) };
        }
    }
}

/// Three panels: 2 rows x 48 columns (12 accumulators, 2 broadcasts and 6 loads of B per 12
/// FMAs, 15 registers); fewer: 4 rows x 16 columns per panel.
///
/// # Safety
/// AVX2 + FMA; `t.c` valid for `t.rows` rows of `t.cols` columns at stride `t.ldc`.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn tile(t: &Tile<'_>) {
    if t.np == 3 {
        for r0 in (0..MR).step_by(2) {
            // SAFETY: the caller's contract; 6 vectors in 3 panels.
            unsafe { kernel::<2, 6>(t, r0, 0) };
        }
        return;
    }
    for q in 0..t.np {
        for r0 in [0, 4] {
            // SAFETY: the caller's contract; vectors 2q, 2q + 1 in panel q.
            unsafe { kernel::<4, 2>(t, r0, 2 * q) };
        }
    }
}
