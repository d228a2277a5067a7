//! The bf16 GEMM in plain Rust: the arithmetic of the module doc, on every CPU.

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
