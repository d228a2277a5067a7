//! f32 rows: the AVX-512 kernel for batches and the AVX2 kernel (equal bits) where the CPU has
//! them (faer's general GEMM path read the weights at ≈ 2/3 of their rate), else faer's product,
//! one vector at a time.

use super::Vectors;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `out[j * rows + r] = block[r, ..] · xs[j]` on this thread: the SIMD kernels
/// where the CPU has them, else faer's, one vector at a time.
pub fn rows_dot(block: &[f32], rows: usize, v: &Vectors<'_>, out: &mut [f32]) {
    let (cols, xs, k) = (v.cols, v.plain, v.k);
    #[cfg(target_arch = "x86_64")]
    if v.paired() {
        // SAFETY: `v` is paired only where AVX-512F, AVX2, FMA and F16C are present.
        return unsafe { super::avx512::f32::rows_dot(block, rows, v, out) };
    }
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
        rows_dot(&a, r, &Vectors::new(&x, 1, c), &mut y);
        rows_dot_faer(&a, r, c, &x, &mut z);
        for (p, q) in y.iter().zip(&z) {
            assert!((p - q).abs() < 1e-5, "{p} vs {q}");
        }
    }
}
