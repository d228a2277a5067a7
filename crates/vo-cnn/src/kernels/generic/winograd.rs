//! The Winograd transforms in plain Rust: the oracle of the SIMD ones.

// The transforms index rows and columns of small matrices by position; iterators would hide
// the transposition.
#![allow(clippy::needless_range_loop)]

use crate::kernels::winograd::OutLane;
use crate::kernels::{Activation, NR};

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

/// [`input16`](crate::kernels::winograd::input16) in plain Rust: the oracle of the others.
///
/// # Safety
/// As [`input16`](crate::kernels::winograd::input16).
pub(crate) unsafe fn input16(plane: &[f32], wp: usize, base: &[u32; NR], dst: *mut f32, stride: usize) {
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

/// [`output16`](crate::kernels::winograd::output16) in plain Rust: the oracle of the others.
///
/// # Safety
/// As [`output16`](crate::kernels::winograd::output16).
pub(crate) unsafe fn output16(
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
