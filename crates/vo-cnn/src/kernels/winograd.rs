//! The transforms of Winograd F(4x4, 3x3) on the points 0, ±2, ±1/2 (see
//! `fast::cook_toom`), for 16 tiles at once (one lane each):
//! - [`input16`]: the 6 x 6 patches `d` at `plane[base[l] + r · wp + c]` → `Bᵀ d B`, the 36
//!   transform positions as 16-lane rows; [`input16_at`] (AVX-512) the same from an unpadded
//!   plane, through per-lane masks ([`Patches`]);
//! - [`output16`]: 36 rows `m` → `Aᵀ m A` + bias, activation, written to the output plane at
//!   `out[off[l] + i · pw + j]` where valid.
//!
//! AVX-512 gathers the patches and scatters the results; AVX2 loads and transposes tiles
//! side by side (gathers the others); the portable version is the oracle.

// The transforms index rows and columns of small matrices by position; iterators would hide
// the transposition.
#![allow(clippy::needless_range_loop)]

use super::{Activation, Isa, NR};

/// `Bᵀ d` of a column of six lanes-vectors.
#[inline(always)]
fn bt6(d: &[[f32; NR]; 6]) -> [[f32; NR]; 6] {
    let mut o = [[0.0; NR]; 6];
    for l in 0..NR {
        let (d0, d1, d2, d3, d4, d5) = (d[0][l], d[1][l], d[2][l], d[3][l], d[4][l], d[5][l]);
        let (a, b) = (d4 - 0.25 * d2, 2.0 * d3 - 0.5 * d1);
        let (c, e) = (d4 - 4.0 * d2, 0.5 * d3 - 2.0 * d1);
        o[0][l] = d0 - 4.25 * d2 + d4;
        o[1][l] = a + b;
        o[2][l] = a - b;
        o[3][l] = c + e;
        o[4][l] = c - e;
        o[5][l] = d1 - 4.25 * d3 + d5;
    }
    o
}

/// `Aᵀ m` of a column of six lanes-vectors.
#[inline(always)]
fn at6(m: &[[f32; NR]; 6]) -> [[f32; NR]; 4] {
    let mut o = [[0.0; NR]; 4];
    for l in 0..NR {
        let (s12, d12) = (m[1][l] + m[2][l], m[1][l] - m[2][l]);
        let (s34, d34) = (m[3][l] + m[4][l], m[3][l] - m[4][l]);
        o[0][l] = m[0][l] + s12 + s34;
        o[1][l] = 2.0 * d12 + 0.5 * d34;
        o[2][l] = 4.0 * s12 + 0.25 * s34;
        o[3][l] = 8.0 * d12 + 0.125 * d34 + m[5][l];
    }
    o
}

/// Where a lane's outputs go: `off[l]` (or `None` for a lane with no tile), and how many of
/// its 4 x 4 rows and columns lie inside the output.
#[derive(Clone, Copy, Debug, Default)]
pub struct OutLane {
    pub off: u32,
    pub rows: u8,
    pub cols: u8,
}

/// `Bᵀ d B` of 16 tiles: transform position t = 6 i + j goes to the 16 floats at
/// `dst + t · stride` (lane l = tile l).
///
/// # Safety
/// `plane[base[l] + r · wp + c]` must be in bounds for r, c < 6; `dst + t · stride` valid for
/// 16 floats for t < 36. AVX-512 writes an aligned `dst` with streaming stores: a thread
/// calls [`super::fence`] before others read what it wrote.
pub unsafe fn input16(isa: Isa, plane: &[f32], wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: AVX-512 is present (the ISA was detected); the caller bounds everything.
        return unsafe { avx512::input16(plane.as_ptr(), wp, base, dst, stride) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: AVX2 is present; as above.
        return unsafe { avx2::input16(plane, wp, base, dst, stride) };
    }
    // SAFETY: the caller's contract.
    unsafe { portable_input16(plane, wp, base, dst, stride) }
}

/// [`input16`] in plain Rust: the oracle of the others.
///
/// # Safety
/// As [`input16`].
unsafe fn portable_input16(plane: &[f32], wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
    let mut rows = [[[0.0f32; NR]; 6]; 6]; // rows[i][c] = (Bᵀ d)[i] of column c
    for c in 0..6 {
        let col: [[f32; NR]; 6] = std::array::from_fn(|r| {
            // SAFETY: the caller bounds the patches.
            std::array::from_fn(|l| unsafe { *plane.get_unchecked(base[l] as usize + r * wp + c) })
        });
        let t = bt6(&col);
        for i in 0..6 {
            rows[i][c] = t[i];
        }
    }
    for (i, row) in rows.iter().enumerate() {
        for (j, v) in bt6(row).iter().enumerate() {
            // SAFETY: the caller's contract.
            unsafe { std::ptr::copy_nonoverlapping(v.as_ptr(), dst.add((i * 6 + j) * stride), NR) };
        }
    }
}

/// Where 16 tiles' 6 x 6 patches lie in an unpadded input plane: element (r, c) of lane l's
/// patch is `src[base[l] + r · rs + c · cs]` where bit l of `rows[r] & cols[c]` is set, and
/// zero (the padding) where it is not. A stride-2 phase is the plane at stride 2.
#[derive(Clone, Copy, Debug, Default)]
pub struct Patches {
    pub base: [i32; NR],
    pub rs: i32,
    pub cs: i32,
    pub rows: [u16; 6],
    pub cols: [u16; 6],
}

/// [`input16`] with the patches read straight from the unpadded input by masked AVX-512
/// gathers, so a layer writes no padded copy of its input (megabytes at the first layers).
/// The same arithmetic as [`input16`] on AVX-512: the same bits as from a padded plane.
///
/// # Safety
/// AVX-512F present; every element whose mask bit is set lies inside `src`'s allocation;
/// `dst` as in [`input16`].
#[cfg(target_arch = "x86_64")]
pub unsafe fn input16_at(src: *const f32, at: &Patches, dst: *mut f32, stride: usize) {
    // SAFETY: the caller's contract.
    unsafe { avx512::input16_at(src, at, dst, stride) }
}

/// `Aᵀ m A` of 16 tiles (row t of `m` at `m + t · stride`, 16 lanes), `act(y + bias)` written
/// where valid.
///
/// # Safety
/// `m + t · stride` valid for 16 floats for t < 36; `out[lane.off + i · pw + j]` in bounds and
/// this caller's for i < rows, j < cols.
#[allow(clippy::too_many_arguments)]
pub unsafe fn output16(
    isa: Isa,
    m: *const f32,
    stride: usize,
    bias: f32,
    act: Activation,
    pw: usize,
    lanes: &[OutLane; NR],
    out: *mut f32,
) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: as above.
        return unsafe { avx512::output16(m, stride, bias, act, pw, lanes, out) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: AVX2 is present; as above.
        return unsafe { avx2::output16(m, stride, bias, act, pw, lanes, out) };
    }
    // SAFETY: the caller's contract.
    unsafe { portable_output16(m, stride, bias, act, pw, lanes, out) }
}

/// [`output16`] in plain Rust: the oracle of the others.
///
/// # Safety
/// As [`output16`].
unsafe fn portable_output16(
    m: *const f32,
    stride: usize,
    bias: f32,
    act: Activation,
    pw: usize,
    lanes: &[OutLane; NR],
    out: *mut f32,
) {
    // SAFETY: the caller's contract.
    let m: [[f32; NR]; 36] = std::array::from_fn(|t| unsafe { *(m.add(t * stride) as *const [f32; NR]) });
    let mut rows = [[[0.0f32; NR]; 4]; 6]; // rows[j][i] = (Aᵀ m)[i] of column j
    for (j, r) in rows.iter_mut().enumerate() {
        let col: [[f32; NR]; 6] = std::array::from_fn(|i| m[i * 6 + j]);
        *r = at6(&col);
    }
    for i in 0..4 {
        let row: [[f32; NR]; 6] = std::array::from_fn(|j| rows[j][i]);
        let y = at6(&row);
        for (l, lane) in lanes.iter().enumerate() {
            if i >= lane.rows as usize {
                continue;
            }
            for (j, yv) in y.iter().enumerate().take(lane.cols as usize) {
                // SAFETY: the caller's contract.
                unsafe { *out.add(lane.off as usize + i * pw + j) = act.apply(yv[l] + bias) };
            }
        }
    }
}

/// `bt6` and `at6` on one ISA's vectors: the same operations in the same order for AVX2 and
/// AVX-512, so the two give the same bits.
#[cfg(target_arch = "x86_64")]
macro_rules! simd_transforms {
    ($v:ty, $set1:ident, $add:ident, $sub:ident, $mul:ident, $fmadd:ident, $fnmadd:ident) => {
        #[inline(always)]
        fn bt6(d: [$v; 6]) -> [$v; 6] {
            // SAFETY (all intrinsics here): only called from functions with the ISA enabled.
            unsafe {
                let s = $set1;
                let a = $fnmadd(s(0.25), d[2], d[4]);
                let b = $fnmadd(s(0.5), d[1], $mul(s(2.0), d[3]));
                let c = $fnmadd(s(4.0), d[2], d[4]);
                let e = $fnmadd(s(2.0), d[1], $mul(s(0.5), d[3]));
                [
                    $add($fnmadd(s(4.25), d[2], d[0]), d[4]),
                    $add(a, b),
                    $sub(a, b),
                    $add(c, e),
                    $sub(c, e),
                    $add($fnmadd(s(4.25), d[3], d[1]), d[5]),
                ]
            }
        }

        #[inline(always)]
        fn at6(m: [$v; 6]) -> [$v; 4] {
            // SAFETY: as above.
            unsafe {
                let s = $set1;
                let (s12, d12) = ($add(m[1], m[2]), $sub(m[1], m[2]));
                let (s34, d34) = ($add(m[3], m[4]), $sub(m[3], m[4]));
                [
                    $add($add(m[0], s12), s34),
                    $fmadd(s(2.0), d12, $mul(s(0.5), d34)),
                    $fmadd(s(4.0), s12, $mul(s(0.25), s34)),
                    $add($fmadd(s(8.0), d12, $mul(s(0.125), d34)), m[5]),
                ]
            }
        }
    };
}
#[cfg(target_arch = "x86_64")]
use simd_transforms;

/// AVX2 + FMA: 16 lanes as two halves of 8. Tiles side by side in a row (the common case)
/// are loaded as rows and transposed in registers instead of gathered (tiles anywhere too,
/// with a few more loads); the output of such
/// tiles is transposed back and stored. The same arithmetic as the AVX-512 version.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Activation, NR, OutLane};
    use std::arch::x86_64::*;

    super::simd_transforms!(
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
    pub(super) unsafe fn input16(plane: &[f32], wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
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
    pub(super) unsafe fn output16(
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
                    *v = crate::kernels::avx2::activate(_mm256_add_ps(*v, b), act);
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
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Activation, NR, OutLane};
    use std::arch::x86_64::*;

    super::simd_transforms!(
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
    pub(super) unsafe fn input16(plane: *const f32, wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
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
    pub(super) unsafe fn input16_at(src: *const f32, at: &super::Patches, dst: *mut f32, stride: usize) {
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

    #[inline(always)]
    fn activate(v: __m512, act: Activation) -> __m512 {
        // SAFETY: as above.
        unsafe {
            match act {
                Activation::None => v,
                Activation::Relu => _mm512_max_ps(v, _mm512_setzero_ps()),
                Activation::LeakyRelu(a) => {
                    let keep = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, _mm512_setzero_ps());
                    _mm512_mask_blend_ps(keep, _mm512_mul_ps(v, _mm512_set1_ps(a)), v)
                }
            }
        }
    }

    /// # Safety
    /// AVX-512F; the output positions in bounds.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn output16(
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
        let side_by_side = rows[3] == u16::MAX
            && cols[3] == u16::MAX
            && (1..NR).all(|l| lanes[l].off == lanes[0].off + (4 * l) as u32);
        let b = _mm512_set1_ps(bias);
        for i in 0..4 {
            let mut row = [_mm512_setzero_ps(); 6];
            for (j, r) in row.iter_mut().enumerate() {
                *r = at[j][i];
            }
            let mut y = at6(row);
            for yv in y.iter_mut() {
                *yv = activate(_mm512_add_ps(*yv, b), act);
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simd_transforms_equal_the_portable_ones_to_rounding() {
        for isa in [Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.available()) {
            // 16 rows: the lowest tiles apart start at row 8 and reach row 13.
            let wp = 80;
            let plane: Vec<f32> = (0..wp * 16).map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0).collect();
            let apart: [u32; NR] = std::array::from_fn(|l| ((l % 6) * 4 + (l / 6) * 4 * wp) as u32);
            let side: [u32; NR] = std::array::from_fn(|l| (3 + 4 * l + wp) as u32);
            // The last lane's patch ends a float before the plane does: gathered.
            let mut at_end = apart;
            at_end[NR - 1] = (plane.len() - 5 * wp - 6) as u32;
            for base in [apart, side, at_end] {
                assert!(
                    base.iter().all(|&b| b as usize + 5 * wp + 5 < plane.len()),
                    "patches inside the plane"
                );
                let (mut a, mut b) = ([[0.0f32; NR]; 36], [[0.0f32; NR]; 36]);
                // SAFETY: every patch lies inside the 16 x 80 plane; a and b hold 36 rows of 16.
                unsafe {
                    input16(Isa::Generic, &plane, wp, &base, a.as_mut_ptr().cast(), NR);
                    input16(isa, &plane, wp, &base, b.as_mut_ptr().cast(), NR);
                }
                let worst = a
                    .iter()
                    .flatten()
                    .zip(b.iter().flatten())
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f32::max);
                assert!(worst < 1e-5, "{isa:?} input: {worst}");
                let apart: [OutLane; NR] = std::array::from_fn(|l| OutLane {
                    off: (l * 16) as u32,
                    rows: 4 - (l % 3) as u8,
                    cols: 4 - (l % 2) as u8,
                });
                let side_by_side: [OutLane; NR] = std::array::from_fn(|l| OutLane {
                    off: (4 * l + 3) as u32,
                    rows: 4,
                    cols: 4,
                });
                check_output(isa, &a, &apart, 4);
                check_output(isa, &a, &side_by_side, 69);
            }
        }
    }

    /// `isa`'s output transform agrees with the portable one and writes the same positions: partial tiles apart
    /// (scattered), 16 whole tiles side by side (interleaved and stored).
    fn check_output(isa: Isa, a: &[[f32; NR]; 36], lanes: &[OutLane; NR], pw: usize) {
        let len = 16 * 16 + 64 + 4 * pw;
        let (mut o1, mut o2) = (vec![7.0f32; len], vec![7.0f32; len]);
        // SAFETY: each lane writes 4 x 4 at its offset with row stride pw, inside len.
        unsafe {
            output16(
                Isa::Generic,
                a.as_ptr().cast(),
                NR,
                0.5,
                Activation::LeakyRelu(0.1),
                pw,
                lanes,
                o1.as_mut_ptr(),
            );
            output16(
                isa,
                a.as_ptr().cast(),
                NR,
                0.5,
                Activation::LeakyRelu(0.1),
                pw,
                lanes,
                o2.as_mut_ptr(),
            );
        }
        let worst = o1.iter().zip(&o2).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-4, "{worst}");
        assert_eq!(
            o1.iter().filter(|v| **v == 7.0).count(),
            o2.iter().filter(|v| **v == 7.0).count(),
            "same positions written"
        );
    }
}
