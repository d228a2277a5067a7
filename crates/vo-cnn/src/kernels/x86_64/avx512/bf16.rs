//! The bf16 GEMM with `VDPBF16PS`: blocks of up to 6 rows x 64 columns of C in registers over
//! a stretch of k (the sums carried through C between stretches), a row's pair broadcast
//! against 16 columns' pairs per instruction. Column tails are masked loads and stores (a
//! zero mask touches no memory).

use crate::kernels::bf16::{PackedA16, PairsB};
use std::arch::x86_64::*;

/// Rows of C per block.
const ROWS: usize = 6;
/// Pairs of k per pass over the row blocks: 96 pairs of 64 columns of B are 24 KB.
const KC: usize = 96;
/// Vectors of 16 columns per block, at most: 6 x 4 accumulators, 4 of B, one of A (29 of 32).
const COLS: usize = 4;

/// The first `w` of 16 lanes.
fn mask(w: usize) -> __mmask16 {
    ((1u32 << w.min(16)) - 1) as __mmask16
}

/// 16 f32 rounded to bf16 (in the low halves of 16 u32) as [`super::round`] does: add
/// 0x7fff plus the kept part's lowest bit, shift; a NaN keeps its top half, made quiet.
#[target_feature(enable = "avx512f")]
fn round16(x: __m512) -> __m512i {
    let b = _mm512_castps_si512(x);
    let lsb = _mm512_and_si512(_mm512_srli_epi32::<16>(b), _mm512_set1_epi32(1));
    let up = _mm512_add_epi32(_mm512_add_epi32(b, _mm512_set1_epi32(0x7fff)), lsb);
    let nan = _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(x, x);
    let quiet = _mm512_or_si512(_mm512_srli_epi32::<16>(b), _mm512_set1_epi32(0x40));
    _mm512_mask_blend_epi32(nan, _mm512_srli_epi32::<16>(up), quiet)
}

/// [`super::Bf16Kernel::pairs`] 16 at a time; the tail masked.
///
/// # Safety
/// The CPU has AVX-512F; the three slices are equally long.
#[target_feature(enable = "avx512f")]
pub unsafe fn pairs(even: &[f32], odd: &[f32], out: &mut [u32]) {
    let n = out.len();
    for i in (0..n).step_by(16) {
        let m = mask(n - i);
        // SAFETY: only the first n - i lanes (at most 16) are touched, inside the slices.
        unsafe {
            let e = _mm512_maskz_loadu_ps(m, even.as_ptr().add(i));
            let o = _mm512_maskz_loadu_ps(m, odd.as_ptr().add(i));
            let p = _mm512_or_si512(round16(e), _mm512_slli_epi32::<16>(round16(o)));
            _mm512_mask_storeu_epi32(out.as_mut_ptr().add(i).cast(), m, p);
        }
    }
}

/// 16 u32 as the 32 bf16 they hold.
fn bh(v: __m512i) -> __m512bh {
    // SAFETY: both are 64 bytes of plain bits.
    unsafe { std::mem::transmute::<__m512i, __m512bh>(v) }
}

/// Where a block lies: rows `r0 ..` of A (rows `cr ..` of C), columns `c0 .. c0 + w`, and
/// the pairs `ks` it sums now (after the earlier ones, whose sums C holds).
#[derive(Clone)]
struct At {
    r0: usize,
    cr: usize,
    c0: usize,
    w: usize,
    ks: std::ops::Range<usize>,
}

/// Rows `rows` of `A · B` into `c` (row-major, `rows.len() x n`): [`KC`] pairs at a time
/// (that much of B stays in L1 across the row blocks), blocks of [`ROWS`] rows by up to
/// `16 COLS` columns with as many vectors as the columns left need. A sum carried from one
/// stretch of pairs to the next through C is the same sum, in the same order.
///
/// # Safety
/// The CPU has AVX-512F and AVX512-BF16; `a.kp` pairs cover `b.k`, `rows` lie in A, `c` is
/// `rows.len() x n`.
#[target_feature(enable = "avx512f,avx512bf16")]
pub unsafe fn gemm(a: &PackedA16, rows: std::ops::Range<usize>, b: PairsB<'_>, c: &mut [f32]) {
    let n = b.n();
    for k0 in (0..a.kp.max(1)).step_by(KC) {
        let ks = k0..(k0 + KC).min(a.kp);
        for r0 in rows.clone().step_by(ROWS) {
            let mut c0 = 0;
            while c0 < n {
                let w = (n - c0).min(16 * COLS);
                let at = At {
                    r0,
                    cr: r0 - rows.start,
                    c0,
                    w,
                    ks: ks.clone(),
                };
                // SAFETY: as the caller promised; the block stays inside A, B and C.
                unsafe {
                    match (rows.end - r0).min(ROWS) {
                        6 => columns::<6>(a, b, c, at),
                        5 => columns::<5>(a, b, c, at),
                        4 => columns::<4>(a, b, c, at),
                        3 => columns::<3>(a, b, c, at),
                        2 => columns::<2>(a, b, c, at),
                        _ => columns::<1>(a, b, c, at),
                    }
                }
                c0 += w;
            }
        }
    }
}

/// The block of `R` rows with as few vectors as cover its columns.
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn columns<const R: usize>(a: &PackedA16, b: PairsB<'_>, c: &mut [f32], at: At) {
    // SAFETY: the caller's promise, passed on.
    unsafe {
        match at.w.div_ceil(16) {
            4 => block::<R, 4>(a, b, c, at),
            3 => block::<R, 3>(a, b, c, at),
            2 => block::<R, 2>(a, b, c, at),
            _ => block::<R, 1>(a, b, c, at),
        }
    }
}

/// `R` rows by `V` vectors of C: its sums so far (zero before the first pair) plus pairs `ks`.
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn block<const R: usize, const V: usize>(a: &PackedA16, b: PairsB<'_>, c: &mut [f32], at: At) {
    let (n, kp) = (b.n(), a.kp);
    let (pairs, rows, base) = b.parts();
    debug_assert_eq!(rows.len(), kp);
    let At { r0, cr, c0, w, ks } = at;
    let masks: [__mmask16; V] = std::array::from_fn(|v| mask(w.saturating_sub(16 * v)));
    // The sums so far: C's masked lanes, or none (a zero mask reads nothing) at the start.
    let carried = if ks.start > 0 { masks } else { [0; V] };
    let mut acc: [[__m512; V]; R] = std::array::from_fn(|r| {
        let from = c.as_ptr().wrapping_add((cr + r) * n + c0);
        // SAFETY: only the masked lanes, inside row cr + r of C, are read.
        std::array::from_fn(|v| unsafe { _mm512_maskz_loadu_ps(carried[v], from.wrapping_add(16 * v)) })
    });
    let bp = pairs.as_ptr().wrapping_add(base + c0);
    let ap = a.pairs.as_ptr();
    for (p, &row) in ks.clone().zip(&rows[ks]) {
        // SAFETY: lanes outside the masks are not read (row p's n pairs lie in B: checked
        // when the view was made); the pointers are only formed (wrapping) outside them.
        let bv: [__m512bh; V] = std::array::from_fn(|v| {
            let at = bp.wrapping_add(row + 16 * v);
            bh(unsafe { _mm512_maskz_loadu_epi32(masks[v], at.cast()) })
        });
        for (r, acc) in acc.iter_mut().enumerate() {
            // SAFETY: row r0 + r < a.m and p < kp: inside A.
            let av = bh(_mm512_set1_epi32(unsafe { *ap.add((r0 + r) * kp + p) } as i32));
            for (acc, bv) in acc.iter_mut().zip(&bv) {
                *acc = _mm512_dpbf16_ps(*acc, av, *bv);
            }
        }
    }
    for (r, acc) in acc.iter().enumerate() {
        let out = c.as_mut_ptr().wrapping_add((cr + r) * n + c0);
        for (v, acc) in acc.iter().enumerate() {
            // SAFETY: only the masked lanes, inside row cr + r of C, are written.
            unsafe { _mm512_mask_storeu_ps(out.wrapping_add(16 * v), masks[v], *acc) };
        }
    }
}
