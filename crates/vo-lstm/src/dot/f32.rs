//! f32 rows: the AVX2 kernel where the CPU has it (faer's general GEMM path read the weights
//! at ≈ 2/3 of its rate), else faer's product, one vector at a time.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `out[j * rows + r] = block[r, ..] · xs[j]` on this thread: the AVX2 kernel ([`super::avx2`])
/// where the CPU has it, else faer's, one vector at a time.
pub fn rows_dot(block: &[f32], rows: usize, cols: usize, xs: &[f32], k: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if super::avx2::f32::available() {
        // SAFETY: AVX2, FMA and F16C are present; the kernel checks the slice lengths.
        return unsafe { super::avx2::f32::rows_dot(block, rows, cols, xs, k, out) };
    }
    for j in 0..k {
        rows_dot_faer(
            block,
            rows,
            cols,
            &xs[j * cols..(j + 1) * cols],
            &mut out[j * rows..(j + 1) * rows],
        );
    }
}

fn rows_dot_faer(block: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    let lhs = MatRef::from_row_major_slice(block, rows, cols);
    let xv = MatRef::from_column_major_slice(x, cols, 1);
    let dst = MatMut::from_column_major_slice_mut(y, rows, 1);
    matmul(dst, Accum::Replace, lhs, xv, 1.0f32, Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faer_fallback_matches_the_simd_kernel_to_rounding() {
        let (r, c) = (13, 45);
        let a: Vec<f32> = (0..r * c).map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5).collect();
        let x: Vec<f32> = (0..c).map(|i| (i as f32 * 0.37).sin()).collect();
        let (mut y, mut z) = (vec![0.0; r], vec![0.0; r]);
        rows_dot(&a, r, c, &x, 1, &mut y);
        rows_dot_faer(&a, r, c, &x, &mut z);
        for (p, q) in y.iter().zip(&z) {
            assert!((p - q).abs() < 1e-5, "{p} vs {q}");
        }
    }
}
