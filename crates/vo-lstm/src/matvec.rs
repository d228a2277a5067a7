//! `y = A x` for a large row-major A, rows split across threads (the LSTM step is bound by
//! reading A once from memory, so every core should stream its own rows).

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `y[r] = Σ_c a[r * cols + c] · x[c]`.
pub fn matvec(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32], threads: usize) {
    assert_eq!(a.len(), rows * cols);
    assert_eq!(x.len(), cols);
    assert_eq!(y.len(), rows);
    // A thread start costs ≈ 50 µs, more than a small matrix takes on one core.
    let threads = if rows * cols < SMALL {
        1
    } else {
        threads.clamp(1, rows.max(1))
    };
    let per = rows.div_ceil(threads);
    std::thread::scope(|s| {
        let mut chunks = y.chunks_mut(per).enumerate().peekable();
        while let Some((t, chunk)) = chunks.next() {
            let r0 = t * per;
            let n = chunk.len();
            let block = &a[r0 * cols..(r0 + n) * cols];
            let mut work = move || rows_dot(block, n, cols, x, chunk);
            if chunks.peek().is_none() {
                work();
            } else {
                s.spawn(work);
            }
        }
    });
}

/// Below this many weights a matrix-vector product stays on the calling thread.
const SMALL: usize = 1 << 16;

/// `y = block · x` on this thread: our AVX2/FMA loop where the CPU has it, else faer's.
fn rows_dot(block: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if fma::available() {
        // SAFETY: AVX2 and FMA are present; `matvec` asserted the slice lengths.
        return unsafe { fma::rows_dot(block, rows, cols, x, y) };
    }
    rows_dot_faer(block, rows, cols, x, y)
}

fn rows_dot_faer(block: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    let lhs = MatRef::from_row_major_slice(block, rows, cols);
    let xv = MatRef::from_column_major_slice(x, cols, 1);
    let dst = MatMut::from_column_major_slice_mut(y, rows, 1);
    matmul(dst, Accum::Replace, lhs, xv, 1.0f32, Par::Seq);
}

/// Streams four rows at a time with two accumulators each: the step is bound by reading the
/// weights, and faer's general GEMM path reads them at ≈ 2/3 of this loop's rate on one core.
#[cfg(target_arch = "x86_64")]
mod fma {
    use std::arch::x86_64::*;

    pub fn available() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
        _mm_cvtss_f32(s)
    }

    /// `y[r] = a[r, ..] · x` for `rows` rows of `a` (row-major, `cols` wide), four rows per
    /// pass so that each load of `x` feeds four FMAs.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `a.len() >= rows * cols`, `x.len() >= cols`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn rows_dot(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
        assert!(a.len() >= rows * cols && x.len() >= cols && y.len() >= rows);
        let main = cols / 16 * 16;
        let xp = x.as_ptr();
        let mut r = 0;
        while r + 4 <= rows {
            let p: [*const f32; 4] = std::array::from_fn(|i| unsafe { a.as_ptr().add((r + i) * cols) });
            let mut acc = [_mm256_setzero_ps(); 8];
            let mut c = 0;
            while c < main {
                let x0 = unsafe { _mm256_loadu_ps(xp.add(c)) };
                let x1 = unsafe { _mm256_loadu_ps(xp.add(c + 8)) };
                for i in 0..4 {
                    let a0 = unsafe { _mm256_loadu_ps(p[i].add(c)) };
                    let a1 = unsafe { _mm256_loadu_ps(p[i].add(c + 8)) };
                    acc[2 * i] = _mm256_fmadd_ps(a0, x0, acc[2 * i]);
                    acc[2 * i + 1] = _mm256_fmadd_ps(a1, x1, acc[2 * i + 1]);
                }
                c += 16;
            }
            for i in 0..4 {
                let mut v = unsafe { hsum(_mm256_add_ps(acc[2 * i], acc[2 * i + 1])) };
                for cc in main..cols {
                    v += a[(r + i) * cols + cc] * x[cc];
                }
                y[r + i] = v;
            }
            r += 4;
        }
        while r < rows {
            let row = &a[r * cols..(r + 1) * cols];
            y[r] = row.iter().zip(x).map(|(p, q)| p * q).sum();
            r += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_naive() {
        let (r, c) = (37, 53);
        let a: Vec<f32> = (0..r * c).map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5).collect();
        let x: Vec<f32> = (0..c).map(|i| (i as f32 * 0.37).sin()).collect();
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
        // Both kernels, whichever `matvec` picks on this CPU.
        let mut y = vec![0.0; r];
        rows_dot_faer(&a, r, c, &x, &mut y);
        check(&y, "faer");
        #[cfg(target_arch = "x86_64")]
        if fma::available() {
            let mut y = vec![0.0; r];
            // SAFETY: checked just above; lengths match.
            unsafe { fma::rows_dot(&a, r, c, &x, &mut y) };
            check(&y, "fma");
        }
    }
}
