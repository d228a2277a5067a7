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

#[cfg(target_arch = "x86_64")]
use super::x86_64::{avx2, avx512};
use super::{Activation, Isa, NR, generic};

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
        return unsafe { avx512::winograd::input16(plane.as_ptr(), wp, base, dst, stride) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: AVX2 is present; as above.
        return unsafe { avx2::winograd::input16(plane, wp, base, dst, stride) };
    }
    // SAFETY: the caller's contract.
    unsafe { generic::winograd::input16(plane, wp, base, dst, stride) }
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
    unsafe { avx512::winograd::input16_at(src, at, dst, stride) }
}

/// `Aᵀ m A` of 16 tiles (row t of `m` at `m + t · stride`, 16 lanes), `act(y + bias)` written
/// where valid.
///
/// # Safety
/// `m + t · stride` valid for 16 floats for t < 36; `out[lane.off + i · pw + j]` in bounds and
/// this caller's for i < rows, j < cols.
pub unsafe fn output16(
    isa: Isa,
    m: *const f32,
    stride: usize,
    (bias, act): (f32, Activation),
    pw: usize,
    lanes: &[OutLane; NR],
    out: *mut f32,
) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: as above.
        return unsafe { avx512::winograd::output16(m, stride, bias, act, pw, lanes, out) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: AVX2 is present; as above.
        return unsafe { avx2::winograd::output16(m, stride, bias, act, pw, lanes, out) };
    }
    // SAFETY: the caller's contract.
    unsafe { generic::winograd::output16(m, stride, bias, act, pw, lanes, out) }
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
pub(crate) use simd_transforms;

#[cfg(test)]
mod tests;
