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
mod avx2;

#[cfg(target_arch = "x86_64")]
mod avx512;

#[cfg(test)]
mod tests;
