//! `y = A x` for a large row-major A, rows split across threads (the LSTM step is bound by
//! reading A once from memory, so every core should stream its own rows), and the same for
//! several vectors at once, which reads A once for all of them.
//!
//! Every output element is computed by the same sequence of operations whichever entry point,
//! thread count or row block produced it, so [`matvecs`] equals [`matvec`] per vector bit for
//! bit: the LSTM stage may batch queued frames without changing a digit of the trajectory.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `y[r] = Σ_c a[r * cols + c] · x[c]`.
pub fn matvec(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32], threads: usize) {
    matvecs(a, rows, cols, x, 1, y, threads)
}

/// `ys[j * rows + r] = Σ_c a[r * cols + c] · xs[j * cols + c]` for `k` vectors.
pub fn matvecs(a: &[f32], rows: usize, cols: usize, xs: &[f32], k: usize, ys: &mut [f32], threads: usize) {
    assert_eq!(a.len(), rows * cols);
    assert_eq!(xs.len(), k * cols);
    assert_eq!(ys.len(), k * rows);
    if rows == 0 || k == 0 {
        return;
    }
    // Waking a worker costs microseconds, more than a small matrix takes on one core.
    let threads = if rows * cols < SMALL { 1 } else { threads.clamp(1, rows) };
    let per = rows.div_ceil(threads);
    // Each thread fills `k x n` for its rows, then writes them into its own rows of `ys`.
    struct Out(*mut f32);
    // SAFETY: each thread writes only the rows r0..r0 + n of every vector.
    unsafe impl Sync for Out {}
    let out = Out(ys.as_mut_ptr());
    let out = &out;
    vo_threads::run(threads, &|t| {
        let r0 = (t * per).min(rows);
        let n = per.min(rows - r0);
        if n == 0 {
            return;
        }
        let mut part = vec![0.0f32; k * n];
        rows_dot(&a[r0 * cols..(r0 + n) * cols], n, cols, xs, k, &mut part);
        for j in 0..k {
            // SAFETY: rows r0..r0 + n of vector j lie inside `ys` and are this thread's.
            unsafe { std::ptr::copy_nonoverlapping(part[j * n..].as_ptr(), out.0.add(j * rows + r0), n) };
        }
    });
}

/// Below this many weights a matrix-vector product stays on the calling thread.
const SMALL: usize = 1 << 16;

/// `out[j * rows + r] = block[r, ..] · xs[j]` on this thread: our AVX2/FMA loop where the CPU
/// has it, else faer's, one vector at a time.
fn rows_dot(block: &[f32], rows: usize, cols: usize, xs: &[f32], k: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if fma::available() {
        // SAFETY: AVX2 and FMA are present; `matvecs` asserted the slice lengths.
        return unsafe { fma::rows_dot(block, rows, cols, xs, k, out) };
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

/// One 8-lane accumulator per (row, vector), FMA over 8 columns at a time, then a fixed
/// horizontal sum and the scalar tail. With one vector, four rows share each load of `x`; with
/// several, each load of a row feeds every vector (the weights are read once per batch, which
/// is what bounds the step: faer's general GEMM path reads them at ≈ 2/3 of this rate).
#[cfg(target_arch = "x86_64")]
mod fma {
    use std::arch::x86_64::*;

    pub fn available() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    #[target_feature(enable = "avx2,fma")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
        _mm_cvtss_f32(s)
    }

    /// Rows `r..r + R` against vectors `j..j + K`.
    ///
    /// # Safety
    /// AVX2 and FMA; rows and vectors in bounds of `a` and `xs`, outputs of `out`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block<const R: usize, const K: usize>(
        a: &[f32],
        r: usize,
        cols: usize,
        xs: &[f32],
        j: usize,
        rows: usize,
        out: &mut [f32],
    ) {
        debug_assert!((r + R) * cols <= a.len() && (j + K) * cols <= xs.len());
        let main = cols / 8 * 8;
        let ap: [*const f32; R] = std::array::from_fn(|i| unsafe { a.as_ptr().add((r + i) * cols) });
        let xp: [*const f32; K] = std::array::from_fn(|q| unsafe { xs.as_ptr().add((j + q) * cols) });
        let mut acc = [[_mm256_setzero_ps(); K]; R];
        let mut c = 0;
        while c < main {
            let av: [__m256; R] = std::array::from_fn(|i| unsafe { _mm256_loadu_ps(ap[i].add(c)) });
            for q in 0..K {
                let xv = unsafe { _mm256_loadu_ps(xp[q].add(c)) };
                for i in 0..R {
                    acc[i][q] = _mm256_fmadd_ps(av[i], xv, acc[i][q]);
                }
            }
            c += 8;
        }
        for i in 0..R {
            for q in 0..K {
                let mut v = hsum(acc[i][q]);
                for cc in main..cols {
                    v += a[(r + i) * cols + cc] * xs[(j + q) * cols + cc];
                }
                out[(j + q) * rows + r + i] = v;
            }
        }
    }

    /// Vectors `j..j + K` against all rows, `R` rows per block.
    ///
    /// # Safety
    /// AVX2 and FMA; `j + K` vectors in `xs`, lengths as in [`rows_dot`].
    #[target_feature(enable = "avx2,fma")]
    unsafe fn pass<const R: usize, const K: usize>(
        a: &[f32],
        rows: usize,
        cols: usize,
        xs: &[f32],
        j: usize,
        out: &mut [f32],
    ) {
        let mut r = 0;
        // SAFETY (both calls): r + R <= rows, resp. r < rows; the caller bounds j + K.
        while r + R <= rows {
            unsafe { block::<R, K>(a, r, cols, xs, j, rows, out) };
            r += R;
        }
        while r < rows {
            unsafe { block::<1, K>(a, r, cols, xs, j, rows, out) };
            r += 1;
        }
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn rows_dot(a: &[f32], rows: usize, cols: usize, xs: &[f32], k: usize, out: &mut [f32]) {
        assert!(a.len() >= rows * cols && xs.len() >= k * cols && out.len() >= k * rows);
        // Register budget (16 ymm): R·K accumulators + R rows + one vector chunk.
        let mut j = 0;
        // SAFETY (all calls): j + K <= k.
        while j + 4 <= k {
            unsafe { pass::<2, 4>(a, rows, cols, xs, j, out) };
            j += 4;
        }
        match k - j {
            3 => unsafe { pass::<3, 3>(a, rows, cols, xs, j, out) },
            2 => unsafe { pass::<4, 2>(a, rows, cols, xs, j, out) },
            1 => unsafe { pass::<4, 1>(a, rows, cols, xs, j, out) },
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(r: usize, c: usize, k: usize) -> (Vec<f32>, Vec<f32>) {
        let a: Vec<f32> = (0..r * c).map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5).collect();
        let x: Vec<f32> = (0..k * c).map(|i| (i as f32 * 0.37).sin()).collect();
        (a, x)
    }

    #[test]
    fn matches_naive() {
        let (r, c) = (37, 53);
        let (a, x) = data(r, c, 1);
        let check = |y: &[f32], what: &str| {
            for (i, yi) in y.iter().enumerate() {
                let want: f64 = (0..c).map(|j| a[i * c + j] as f64 * x[j] as f64).sum();
                assert!((*yi as f64 - want).abs() < 1e-5, "{what}: row {i}: {yi} vs {want}");
            }
        };
        for t in [1, 2, 5] {
            let mut y = vec![0.0; r];
            matvec(&a, r, c, &x, &mut y, t);
            check(&y, &format!("{t} threads"));
        }
        // faer's kernel too, whichever `matvec` picks on this CPU.
        let mut y = vec![0.0; r];
        rows_dot_faer(&a, r, c, &x, &mut y);
        check(&y, "faer");
    }

    #[test]
    fn batches_and_thread_counts_give_the_same_bits() {
        // Big enough to use threads; odd sizes for every row and column remainder.
        for (r, c) in [(4003, 37), (37, 53), (6, 8), (1, 1)] {
            let k = 7;
            let (a, xs) = data(r, c, k);
            let mut alone = vec![0.0; k * r];
            for j in 0..k {
                matvec(&a, r, c, &xs[j * c..(j + 1) * c], &mut alone[j * r..(j + 1) * r], 1);
            }
            for (kk, t) in [(7, 1), (7, 2), (6, 3), (5, 3), (4, 2), (2, 1), (1, 2)] {
                let mut ys = vec![0.0; kk * r];
                matvecs(&a, r, c, &xs[..kk * c], kk, &mut ys, t);
                assert!(
                    ys.iter().zip(&alone).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{r}x{c}: {kk} vectors on {t} threads differ from one at a time"
                );
            }
        }
    }
}
