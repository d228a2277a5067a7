//! `y = A x` for a large row-major A, rows split across threads (the LSTM step is bound by
//! reading A once from memory, so every core should stream its own rows).

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `y[r] = Σ_c a[r * cols + c] · x[c]`.
pub fn matvec(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32], threads: usize) {
    assert_eq!(a.len(), rows * cols);
    assert_eq!(x.len(), cols);
    assert_eq!(y.len(), rows);
    let threads = threads.clamp(1, rows.max(1));
    let per = rows.div_ceil(threads);
    let xv = MatRef::from_column_major_slice(x, cols, 1);
    std::thread::scope(|s| {
        let mut chunks = y.chunks_mut(per).enumerate().peekable();
        while let Some((t, chunk)) = chunks.next() {
            let r0 = t * per;
            let n = chunk.len();
            let block = &a[r0 * cols..(r0 + n) * cols];
            let mut work = move || {
                let lhs = MatRef::from_row_major_slice(block, n, cols);
                let dst = MatMut::from_column_major_slice_mut(chunk, n, 1);
                matmul(dst, Accum::Replace, lhs, xv, 1.0f32, Par::Seq);
            };
            if chunks.peek().is_none() {
                work();
            } else {
                s.spawn(work);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_naive() {
        let (r, c) = (37, 53);
        let a: Vec<f32> = (0..r * c).map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5).collect();
        let x: Vec<f32> = (0..c).map(|i| (i as f32 * 0.37).sin()).collect();
        for t in [1, 2, 5] {
            let mut y = vec![0.0; r];
            matvec(&a, r, c, &x, &mut y, t);
            for (i, yi) in y.iter().enumerate() {
                let want: f64 = (0..c).map(|j| a[i * c + j] as f64 * x[j] as f64).sum();
                assert!((*yi as f64 - want).abs() < 1e-5);
            }
        }
    }
}
