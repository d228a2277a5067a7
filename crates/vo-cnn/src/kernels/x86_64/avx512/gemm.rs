//! AVX-512 micro-kernel: 8 rows x up to 48 columns of accumulators (24 zmm), one broadcast of
//! A and three loads of B per k.

use super::activate;
use crate::kernels::gemm::{MR, NR, Tile};
use std::arch::x86_64::*;

/// K steps the streams are fetched ahead.
const PREFETCH: usize = 8;

fn col_mask(cols: usize, q: usize) -> __mmask16 {
    let c = cols.saturating_sub(q * NR).min(NR);
    ((1u32 << c) - 1) as __mmask16
}

/// # Safety
/// AVX-512F; `t.c` valid for `t.rows` rows of `t.cols` columns at stride `t.ldc`; `t.a` holds
/// `t.kc * MR` floats and each of the first `NP` B panels `t.kc * NR`.
#[target_feature(enable = "avx512f")]
unsafe fn kernel<const NP: usize>(t: &Tile<'_>) {
    let mut acc = [[_mm512_setzero_ps(); NP]; MR];
    let masks: [__mmask16; NP] = std::array::from_fn(|q| col_mask(t.cols, q));
    // Loops over all MR rows with the bound tested inside keep every index constant, so the
    // accumulators stay in registers (a loop to `t.rows` would put them in memory).
    if t.accumulate {
        for (r, row) in acc.iter_mut().enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                if r < t.rows {
                    // SAFETY: row r < rows, columns q·NR.. under the mask: inside C.
                    *v = unsafe { _mm512_maskz_loadu_ps(masks[q], t.c.add(r * t.ldc + q * NR)) };
                }
            }
        }
    }
    let a = t.a.as_ptr();
    let b: [*const f32; NP] = std::array::from_fn(|q| t.b[q].as_ptr());
    for kk in 0..t.kc {
        // Panels are streamed once from L2/L3: fetch a few k's ahead (a prefetch past the end
        // of a panel is harmless).
        for bq in b.iter() {
            _mm_prefetch::<_MM_HINT_T0>(bq.wrapping_add((kk + PREFETCH) * NR).cast());
        }
        if kk % 2 == 0 {
            _mm_prefetch::<_MM_HINT_T0>(a.wrapping_add((kk + PREFETCH) * MR).cast());
            _mm_prefetch::<_MM_HINT_T1>(t.a_next.wrapping_add(kk * MR).cast());
        }
        // SAFETY: kk < kc: inside the panels.
        let bv: [__m512; NP] = std::array::from_fn(|q| unsafe { _mm512_loadu_ps(b[q].add(kk * NR)) });
        for (r, row) in acc.iter_mut().enumerate() {
            // SAFETY: kk·MR + r < kc·MR.
            let av = _mm512_set1_ps(unsafe { *a.add(kk * MR + r) });
            for (q, v) in row.iter_mut().enumerate() {
                *v = _mm512_fmadd_ps(av, bv[q], *v);
            }
        }
    }
    // SAFETY: the caller's contract.
    unsafe { store::<NP>(&acc, t, &masks) };
}

/// Writes the accumulators (after the epilogue). Out of line: the kernel's loop keeps them in
/// registers and hands them over once, instead of keeping a copy in memory all along.
///
/// # Safety
/// As [`kernel`].
#[target_feature(enable = "avx512f")]
#[inline(never)]
unsafe fn store<const NP: usize>(acc: &[[__m512; NP]; MR], t: &Tile<'_>, masks: &[__mmask16; NP]) {
    for (r, row) in acc.iter().enumerate().take(t.rows) {
        let bias = t.epi.map(|(b, act)| (_mm512_set1_ps(b[r]), act));
        for (q, v) in row.iter().enumerate() {
            let mut x = *v;
            if let Some((b, act)) = bias {
                x = activate(_mm512_add_ps(x, b), act);
            }
            // SAFETY: row r < rows, columns q·NR.. under the mask: inside C.
            unsafe { _mm512_mask_storeu_ps(t.c.add(r * t.ldc + q * NR), masks[q], x) };
        }
    }
}

/// # Safety
/// As [`kernel`].
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn tile(t: &Tile<'_>) {
    // SAFETY: the caller's contract, for the np panels the tile has.
    unsafe {
        match t.np {
            1 => kernel::<1>(t),
            2 => kernel::<2>(t),
            _ => kernel::<3>(t),
        }
    }
}
