//! The bf16 GEMM in plain Rust: the arithmetic of the module doc, on every CPU.

#[cfg(test)]
use crate::kernels::bf16::tiled::T as TILE;
use crate::kernels::bf16::{PackedA16, PairsB, widen};

/// One output: the pairs of a row of A against a column of B, in order.
pub fn dot(a: &[u32], b: impl Iterator<Item = u32>) -> f32 {
    let mut acc = 0.0f32;
    for (x, y) in a.iter().zip(b) {
        let (x0, x1) = (widen(*x as u16), widen((*x >> 16) as u16));
        let (y0, y1) = (widen(y as u16), widen((y >> 16) as u16));
        // Exact products; each sum rounded to f32, the odd k first.
        acc += x1 * y1;
        acc += x0 * y0;
    }
    acc
}

/// Rows `rows` of `A · B` into `c` (row-major, `rows.len() x n`).
pub fn gemm(a: &PackedA16, rows: std::ops::Range<usize>, b: PairsB<'_>, c: &mut [f32]) {
    let n = b.n();
    for (r, row) in rows.zip(c.chunks_exact_mut(n.max(1))) {
        let ar = &a.pairs[r * a.kp..(r + 1) * a.kp];
        for (col, out) in row.iter_mut().enumerate() {
            *out = dot(ar, (0..a.kp).map(|p| b.row(p)[col]));
        }
    }
}

#[cfg(test)]
/// One output summed as AMX's tiles sum it (`kernels/bf16/tiled`): per 16 pairs, the
/// even and the odd products apart from zero, then joined, then added.
pub fn dot_tiled(a: &[u32], b: impl Iterator<Item = u32>) -> f32 {
    let (mut acc, mut even, mut odd) = (0.0f32, 0.0f32, 0.0f32);
    for (p, (x, y)) in a.iter().zip(b).enumerate() {
        even += widen(*x as u16) * widen(y as u16);
        odd += widen((*x >> 16) as u16) * widen((y >> 16) as u16);
        if p % TILE == TILE - 1 || p + 1 == a.len() {
            acc += even + odd;
            (even, odd) = (0.0, 0.0);
        }
    }
    acc
}

#[cfg(test)]
/// [`gemm`] summed as [`dot_tiled`] sums: the oracle of the tile blocking.
pub fn gemm_tiled(a: &PackedA16, rows: std::ops::Range<usize>, b: PairsB<'_>, c: &mut [f32]) {
    let n = b.n();
    for (r, row) in rows.zip(c.chunks_exact_mut(n.max(1))) {
        let ar = &a.pairs[r * a.kp..(r + 1) * a.kp];
        for (col, out) in row.iter_mut().enumerate() {
            *out = dot_tiled(ar, (0..a.kp).map(|p| b.row(p)[col]));
        }
    }
}
