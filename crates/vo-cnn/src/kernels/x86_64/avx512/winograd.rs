//! AVX-512F: the 16 lanes in one zmm; patches gathered, outputs scattered.

use crate::kernels::winograd::{OutLane, simd_transforms};
use crate::kernels::{Activation, NR};
use std::arch::x86_64::*;

simd_transforms!(
    __m512,
    _mm512_set1_ps,
    _mm512_add_ps,
    _mm512_sub_ps,
    _mm512_mul_ps,
    _mm512_fmadd_ps,
    _mm512_fnmadd_ps
);

/// # Safety
/// AVX-512F; the patches in bounds.
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn input16(plane: *const f32, wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
    // SAFETY: 16 u32 lanes.
    let lanes = unsafe { _mm512_loadu_si512(base.as_ptr().cast()) };
    let load = |r: usize, c: usize| {
        let idx = _mm512_add_epi32(lanes, _mm512_set1_epi32((r * wp + c) as i32));
        // SAFETY: the caller bounds every lane's patch.
        unsafe { _mm512_i32gather_ps::<4>(idx, plane) }
    };
    // SAFETY: the caller's contract.
    unsafe { transform_store(load, dst, stride) }
}

/// # Safety
/// AVX-512F; as [`super::input16_at`].
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn input16_at(src: *const f32, at: &crate::kernels::winograd::Patches, dst: *mut f32, stride: usize) {
    // SAFETY: 16 i32 lanes.
    let lanes = unsafe { _mm512_loadu_si512(at.base.as_ptr().cast()) };
    let load = |r: usize, c: usize| {
        let idx = _mm512_add_epi32(lanes, _mm512_set1_epi32(r as i32 * at.rs + c as i32 * at.cs));
        // SAFETY: the caller bounds every element whose mask bit is set; the others are
        // not read.
        unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), at.rows[r] & at.cols[c], idx, src) }
    };
    // SAFETY: the caller's contract.
    unsafe { transform_store(load, dst, stride) }
}

/// `Bᵀ d B` of the patches `load(r, c)` gives, stored as [`super::input16`] stores them.
///
/// # Safety
/// AVX-512F; `dst + t · stride` valid for 16 floats for t < 36.
#[inline(always)]
unsafe fn transform_store(load: impl Fn(usize, usize) -> __m512, dst: *mut f32, stride: usize) {
    // Filled in place, not zeroed first (that was a 2 KB memset per call).
    let mut rows = std::mem::MaybeUninit::<[[__m512; 6]; 6]>::uninit();
    let at = rows.as_mut_ptr().cast::<__m512>();
    for c in 0..6 {
        let col: [__m512; 6] = std::array::from_fn(|r| load(r, c));
        let t = bt6(col);
        for (i, ti) in t.into_iter().enumerate() {
            // SAFETY: element (i, c) of the 6 x 6 array.
            unsafe { at.add(i * 6 + c).write(ti) };
        }
    }
    // SAFETY: all 36 elements were written above.
    let rows = unsafe { rows.assume_init() };
    // V is written once and read by the GEMMs after a barrier, megabytes later: streaming
    // stores skip reading each line before it is overwritten (conv2 on 2 threads 9.0 ->
    // 7.6-7.9 ms on an AVX-512 Xeon). They need whole aligned vectors.
    let stream = (dst as usize).is_multiple_of(64) && stride.is_multiple_of(NR);
    for (i, row) in rows.iter().enumerate() {
        let t = bt6(*row);
        for (j, x) in t.iter().enumerate() {
            let at = dst.wrapping_add((i * 6 + j) * stride);
            // SAFETY: the caller's contract; `stream` checked the alignment.
            unsafe {
                if stream {
                    _mm512_stream_ps(at, *x)
                } else {
                    _mm512_storeu_ps(at, *x)
                }
            }
        }
    }
}

/// # Safety
/// AVX-512F; the output positions in bounds.
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn output16(
    m: *const f32,
    stride: usize,
    bias: f32,
    act: Activation,
    pw: usize,
    lanes: &[OutLane; NR],
    out: *mut f32,
) {
    let off: [i32; NR] = std::array::from_fn(|l| lanes[l].off as i32);
    // SAFETY: 16 i32 lanes.
    let off = unsafe { _mm512_loadu_si512(off.as_ptr().cast()) };
    // The lanes with at least i + 1 valid rows, and columns.
    let (mut rows, mut cols) = ([0 as __mmask16; 4], [0 as __mmask16; 4]);
    for (l, lane) in lanes.iter().enumerate() {
        for i in 0..4 {
            rows[i] |= ((i < lane.rows as usize) as u16) << l;
            cols[i] |= ((i < lane.cols as usize) as u16) << l;
        }
    }
    let mut at = [[_mm512_setzero_ps(); 4]; 6];
    for (j, col) in at.iter_mut().enumerate() {
        let mut v = [_mm512_setzero_ps(); 6];
        for (i, vi) in v.iter_mut().enumerate() {
            // SAFETY: the caller's contract.
            *vi = unsafe { _mm512_loadu_ps(m.add((i * 6 + j) * stride)) };
        }
        *col = at6(v);
    }
    // Sixteen whole tiles side by side in one tile row (most panels): each output row's
    // 64 values are contiguous, so they are interleaved in registers and stored, not
    // scattered (a scatter costs a store per lane).
    let side_by_side =
        rows[3] == u16::MAX && cols[3] == u16::MAX && (1..NR).all(|l| lanes[l].off == lanes[0].off + (4 * l) as u32);
    let b = _mm512_set1_ps(bias);
    for i in 0..4 {
        let mut row = [_mm512_setzero_ps(); 6];
        for (j, r) in row.iter_mut().enumerate() {
            *r = at[j][i];
        }
        let mut y = at6(row);
        for yv in y.iter_mut() {
            *yv = super::activate(_mm512_add_ps(*yv, b), act);
        }
        if side_by_side {
            // SAFETY: the 64 outputs of row i from lanes[0].off are inside the plane.
            unsafe { store_interleaved(&y, out.add(lanes[0].off as usize + i * pw)) };
            continue;
        }
        for (j, yv) in y.iter().enumerate() {
            let mask = rows[i] & cols[j];
            let idx = _mm512_add_epi32(off, _mm512_set1_epi32((i * pw + j) as i32));
            // SAFETY: the caller bounds every lane's valid outputs.
            unsafe { _mm512_mask_i32scatter_ps::<4>(out.cast(), mask, idx, *yv) };
        }
    }
}

/// `dst[4 l + j] = y[j][l]` for the 16 lanes l and j < 4, as four full stores.
///
/// # Safety
/// AVX-512F; `dst` valid for 64 floats.
#[target_feature(enable = "avx512f")]
unsafe fn store_interleaved(y: &[__m512; 4], dst: *mut f32) {
    for (k, idx) in PAIRS.iter().enumerate() {
        // SAFETY: 16 i32 lanes.
        let idx = unsafe { _mm512_loadu_si512(idx.as_ptr().cast()) };
        let v01 = _mm512_permutex2var_ps(y[0], idx, y[1]);
        let v23 = _mm512_permutex2var_ps(y[2], idx, y[3]);
        // Columns 2 and 3 (e % 4 ≥ 2) come from the second pair.
        let v = _mm512_mask_blend_ps(0xCCCC, v01, v23);
        // SAFETY: vector k of the 64 floats.
        unsafe { _mm512_storeu_ps(dst.add(16 * k), v) };
    }
}

/// Output vector k, element e is lane (16 k + e) / 4, column j = e % 4; the two-source
/// permutes of (y0, y1) and (y2, y3) take lane | (j % 2) · 16.
const PAIRS: [[i32; NR]; 4] = {
    let mut t = [[0i32; NR]; 4];
    let mut k = 0;
    while k < 4 {
        let mut e = 0;
        while e < NR {
            t[k][e] = ((16 * k + e) / 4) as i32 | (((e % 4) % 2) as i32) << 4;
            e += 1;
        }
        k += 1;
    }
    t
};
