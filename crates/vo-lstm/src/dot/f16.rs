//! f16 rows, widened to f32 in registers and accumulated in f32: half the bytes of the f32
//! rows per step, which is what bounds the step. F16C + FMA where the CPU has them (every
//! AVX2 x86 CPU so far), else a portable loop.

use super::Vectors;
use half::f16;

/// `out[j * rows + r] = block[r, ..] · xs[j]` on this thread.
pub fn rows_dot(block: &[f16], rows: usize, v: &Vectors<'_>, out: &mut [f32]) {
    let (cols, xs, k) = (v.cols, v.plain, v.k);
    #[cfg(target_arch = "x86_64")]
    if v.paired() {
        // SAFETY: `v` is paired only where AVX-512F, AVX2, FMA and F16C are present.
        return unsafe { super::avx512::f16::rows_dot(block, rows, v, out) };
    }
    #[cfg(target_arch = "x86_64")]
    if super::avx2::f16::available() {
        // SAFETY: F16C, AVX2 and FMA are present; the kernel checks the slice lengths.
        return unsafe { super::avx2::f16::rows_dot(block, rows, cols, xs, k, out) };
    }
    portable(block, rows, cols, xs, k, out)
}

/// Eight running sums per (row, vector) like the SIMD kernel, so that the compiler can
/// vectorise the loop; each output is computed alone, whatever `rows` and `k` are.
fn portable(block: &[f16], rows: usize, cols: usize, xs: &[f32], k: usize, out: &mut [f32]) {
    assert!(block.len() >= rows * cols && xs.len() >= k * cols && out.len() >= k * rows);
    let mut row = vec![0.0f32; cols];
    for r in 0..rows {
        half::slice::HalfFloatSliceExt::convert_to_f32_slice(&block[r * cols..(r + 1) * cols], &mut row);
        for j in 0..k {
            let x = &xs[j * cols..(j + 1) * cols];
            let mut acc = [0.0f32; 8];
            let main = cols / 8 * 8;
            for (w8, x8) in row[..main].chunks_exact(8).zip(x[..main].chunks_exact(8)) {
                for l in 0..8 {
                    acc[l] = w8[l].mul_add(x8[l], acc[l]);
                }
            }
            let mut v = acc.iter().sum::<f32>();
            for c in main..cols {
                v += row[c] * x[c];
            }
            out[j * rows + r] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn portable_loop_matches_the_simd_kernel_to_rounding_and_batches_alike() {
        let (r, c, k) = (11, 61, 5);
        let a: Vec<f16> = (0..r * c)
            .map(|i| f16::from_f32(((i * 31) % 23) as f32 / 23.0 - 0.5))
            .collect();
        let x: Vec<f32> = (0..k * c).map(|i| (i as f32 * 0.29).cos()).collect();
        let (mut y, mut z) = (vec![0.0; k * r], vec![0.0; k * r]);
        rows_dot(&a, r, &Vectors::new(&x, k, c), &mut y);
        portable(&a, r, c, &x, k, &mut z);
        for (p, q) in y.iter().zip(&z) {
            assert!((p - q).abs() < 1e-5, "{p} vs {q}");
        }
        for j in 0..k {
            let mut one = vec![0.0; r];
            portable(&a, r, c, &x[j * c..(j + 1) * c], 1, &mut one);
            assert_eq!(one, z[j * r..(j + 1) * r], "vector {j} alone");
        }
    }
}
