//! AVX2 + FMA: 16 lanes as two halves of 8. Tiles side by side in a row (the common case)
//! are loaded as rows and transposed in registers instead of gathered (tiles anywhere too,
//! with a few more loads); the output of such
//! tiles is transposed back and stored. The same arithmetic as the AVX-512 version.

// The transforms index rows and columns of small matrices by position; iterators would hide
// the transposition.
#![allow(clippy::needless_range_loop)]

use crate::kernels::winograd::{OutLane, simd_transforms};
use crate::kernels::{Activation, NR};
use std::arch::x86_64::*;

simd_transforms!(
    __m256,
    _mm256_set1_ps,
    _mm256_add_ps,
    _mm256_sub_ps,
    _mm256_mul_ps,
    _mm256_fmadd_ps,
    _mm256_fnmadd_ps
);

/// A 4 x 4 transpose in each 128-bit half: element k of half h of result j is element j
/// of half h of `v[k]`.
#[inline(always)]
fn transpose4(v: [__m256; 4]) -> [__m256; 4] {
    // SAFETY: as above.
    unsafe {
        let t0 = _mm256_unpacklo_ps(v[0], v[1]);
        let t1 = _mm256_unpackhi_ps(v[0], v[1]);
        let t2 = _mm256_unpacklo_ps(v[2], v[3]);
        let t3 = _mm256_unpackhi_ps(v[2], v[3]);
        [
            _mm256_shuffle_ps::<0x44>(t0, t2),
            _mm256_shuffle_ps::<0xEE>(t0, t2),
            _mm256_shuffle_ps::<0x44>(t1, t3),
            _mm256_shuffle_ps::<0xEE>(t1, t3),
        ]
    }
}

/// Floats `a..a + 4` and `b..b + 4` of `p` as one vector.
///
/// # Safety
/// Both inside `p`'s allocation.
#[inline(always)]
unsafe fn load2(p: *const f32, a: usize, b: usize) -> __m256 {
    // SAFETY: the caller's contract.
    unsafe { _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(p.add(a))), _mm_loadu_ps(p.add(b))) }
}

/// Columns 0..6 of a patch row of 8 tiles side by side: lane l of result c is `p[4 l + c]`.
///
/// # Safety
/// `p` valid for 36 floats.
#[inline(always)]
unsafe fn row_side(p: *const f32) -> [__m256; 6] {
    // SAFETY: chunks up to p[32..36].
    let v = unsafe { [load2(p, 0, 16), load2(p, 4, 20), load2(p, 8, 24), load2(p, 12, 28)] };
    let [c0, c1, c2, c3] = transpose4(v);
    // SAFETY: as above.
    let w = [v[1], v[2], v[3], unsafe { load2(p, 16, 32) }];
    let [c4, c5, _, _] = transpose4(w);
    [c0, c1, c2, c3, c4, c5]
}

/// Columns 0..6 of row `off` of the patches of 8 tiles anywhere: lane l of result c is
/// `p[lanes[l] + off + c]` (each tile's 8 floats loaded as two halves, transposed).
///
/// # Safety
/// `p[lanes[l] + off .. + 8]` inside `p`'s allocation for every l.
#[inline(always)]
unsafe fn row_corners(p: *const f32, lanes: &[u32], off: usize) -> [__m256; 6] {
    let at = |l: usize| lanes[l] as usize + off;
    // SAFETY (both): the caller's contract.
    let lo: [__m256; 4] = std::array::from_fn(|k| unsafe { load2(p, at(k), at(k + 4)) });
    let hi: [__m256; 4] = std::array::from_fn(|k| unsafe { load2(p, at(k) + 4, at(k + 4) + 4) });
    let [c0, c1, c2, c3] = transpose4(lo);
    let [c4, c5, _, _] = transpose4(hi);
    [c0, c1, c2, c3, c4, c5]
}

/// # Safety
/// AVX2 + FMA; as [`super::input16`].
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn input16(plane: &[f32], wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
    let side = (1..NR).all(|l| base[l] == base[0] + 4 * l as u32) && base[0] as usize + 5 * wp + 68 <= plane.len();
    // Tiles anywhere are loaded row by row as well where 8 floats of every patch row lie
    // inside the plane (all but a patch in the plane's last columns of its last row);
    // only those are gathered.
    let loadable = base
        .iter()
        .max()
        .is_some_and(|&b| b as usize + 5 * wp + 8 <= plane.len());
    for half in 0..2 {
        let lanes = &base[8 * half..8 * half + 8];
        // SAFETY: 8 u32 lanes.
        let idx = unsafe { _mm256_loadu_si256(lanes.as_ptr().cast()) };
        let mut d = [[_mm256_setzero_ps(); 6]; 6]; // d[r][c]
        for (r, row) in d.iter_mut().enumerate() {
            *row = if side {
                // SAFETY: checked above: the 16 tiles' rows lie inside the plane.
                unsafe { row_side(plane.as_ptr().add(lanes[0] as usize + r * wp)) }
            } else if loadable {
                // SAFETY: checked above: 8 floats of each patch row lie inside the plane.
                unsafe { row_corners(plane.as_ptr(), lanes, r * wp) }
            } else {
                std::array::from_fn(|c| {
                    let at = _mm256_add_epi32(idx, _mm256_set1_epi32((r * wp + c) as i32));
                    // SAFETY: the caller bounds every lane's patch.
                    unsafe { _mm256_i32gather_ps::<4>(plane.as_ptr(), at) }
                })
            };
        }
        let mut rows = [[_mm256_setzero_ps(); 6]; 6];
        for c in 0..6 {
            let t = bt6([d[0][c], d[1][c], d[2][c], d[3][c], d[4][c], d[5][c]]);
            for i in 0..6 {
                rows[i][c] = t[i];
            }
        }
        for (i, row) in rows.iter().enumerate() {
            for (j, x) in bt6(*row).iter().enumerate() {
                // SAFETY: the caller's contract.
                unsafe { _mm256_storeu_ps(dst.add((i * 6 + j) * stride + 8 * half), *x) };
            }
        }
    }
}

/// # Safety
/// AVX2 + FMA; as [`super::output16`].
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn output16(
    m: *const f32,
    stride: usize,
    bias: f32,
    act: Activation,
    pw: usize,
    lanes: &[OutLane; NR],
    out: *mut f32,
) {
    let side_by_side = lanes.iter().all(|l| l.rows == 4 && l.cols == 4)
        && (1..NR).all(|l| lanes[l].off == lanes[0].off + (4 * l) as u32);
    let b = _mm256_set1_ps(bias);
    for half in 0..2 {
        let mut at = [[_mm256_setzero_ps(); 4]; 6];
        for (j, col) in at.iter_mut().enumerate() {
            // SAFETY: the caller's contract.
            *col = at6(std::array::from_fn(|i| unsafe {
                _mm256_loadu_ps(m.add((i * 6 + j) * stride + 8 * half))
            }));
        }
        for i in 0..4 {
            let mut y = at6(std::array::from_fn(|j| at[j][i]));
            for v in y.iter_mut() {
                *v = super::activate(_mm256_add_ps(*v, b), act);
            }
            if side_by_side {
                // SAFETY: the 32 outputs of row i of these 8 tiles are inside the plane.
                unsafe { store_interleaved(&y, out.add(lanes[8 * half].off as usize + i * pw)) };
                continue;
            }
            let mut v = [[0.0f32; 8]; 4];
            for (j, yv) in y.iter().enumerate() {
                // SAFETY: 8 floats.
                unsafe { _mm256_storeu_ps(v[j].as_mut_ptr(), *yv) };
            }
            for (l, lane) in lanes[8 * half..8 * half + 8].iter().enumerate() {
                if i < lane.rows as usize {
                    for (j, vj) in v.iter().enumerate().take(lane.cols as usize) {
                        // SAFETY: the caller bounds every lane's valid outputs.
                        unsafe { *out.add(lane.off as usize + i * pw + j) = vj[l] };
                    }
                }
            }
        }
    }
}

/// `dst[4 l + j] = y[j][l]` for 8 lanes l and j < 4, as four full stores.
///
/// # Safety
/// AVX2; `dst` valid for 32 floats.
#[inline(always)]
unsafe fn store_interleaved(y: &[__m256; 4], dst: *mut f32) {
    // Half h of t[k] is lane k + 4 h's four outputs.
    let t = transpose4(*y);
    // SAFETY: as the contract; the permutes only need AVX.
    unsafe {
        _mm256_storeu_ps(dst, _mm256_permute2f128_ps::<0x20>(t[0], t[1]));
        _mm256_storeu_ps(dst.add(8), _mm256_permute2f128_ps::<0x20>(t[2], t[3]));
        _mm256_storeu_ps(dst.add(16), _mm256_permute2f128_ps::<0x31>(t[0], t[1]));
        _mm256_storeu_ps(dst.add(24), _mm256_permute2f128_ps::<0x31>(t[2], t[3]));
    }
}
