//! `y = A x` for a large row-major A, blocks of rows shared by threads (the LSTM step is bound by
//! reading A once from memory, so every core should stream its own rows), and the same for
//! several vectors at once, which reads A once for all of them.
//!
//! Every output element is computed by the same sequence of operations whichever entry point,
//! thread count or row block produced it ([`Weight::rows_dot`]), so [`matvecs`] equals
//! [`matvec`] per vector bit for bit: the LSTM stage may batch queued frames without changing a
//! digit of the trajectory.

use crate::weights::{Vectors, Weight};

/// `y[r] = Σ_c a[r * cols + c] · x[c]`.
pub fn matvec<W: Weight>(a: &[W], rows: usize, cols: usize, x: &[f32], y: &mut [f32], threads: usize) {
    matvecs(a, rows, cols, x, 1, y, threads)
}

/// `ys[j * rows + r] = Σ_c a[r * cols + c] · xs[j * cols + c]` for `k` vectors.
pub fn matvecs<W: Weight>(a: &[W], rows: usize, cols: usize, xs: &[f32], k: usize, ys: &mut [f32], threads: usize) {
    assert_eq!(a.len(), rows * cols);
    assert_eq!(xs.len(), k * cols);
    assert_eq!(ys.len(), k * rows);
    if rows == 0 || k == 0 {
        return;
    }
    // Waking a worker costs microseconds, more than a small matrix takes on one core.
    let threads = if rows * cols < SMALL { 1 } else { threads.clamp(1, rows) };
    // Blocks of rows from a shared counter: a thread whose core another process is using
    // takes fewer (static halves waited for the slower one). Each block fills `k x n` for its
    // rows, then writes them into those rows of `ys`.
    let block = if threads == 1 { rows } else { BLOCK_ROWS };
    let blocks = rows.div_ceil(block);
    let out = vo_threads::Disjoint::new(ys);
    let out = &out;
    let xs = Vectors::new(xs, k, cols);
    let xs = &xs;
    let items = vo_threads::Items::new();
    vo_threads::run(threads, &|_| {
        let mut part = Vec::new();
        items.each(blocks, 1, |b| {
            let r0 = b * block;
            let n = block.min(rows - r0);
            part.resize(k * n, 0.0);
            W::rows_dot(&a[r0 * cols..(r0 + n) * cols], n, xs, &mut part);
            for j in 0..k {
                // SAFETY: rows r0..r0 + n of vector j are this block's.
                unsafe { out.slice_mut(j * rows + r0, n) }.copy_from_slice(&part[j * n..(j + 1) * n]);
            }
        });
    });
}

/// Rows per block when threads share a product (4000-row gate matrices: 63 blocks).
const BLOCK_ROWS: usize = 64;

/// Below this many weights a matrix-vector product stays on the calling thread.
const SMALL: usize = 1 << 16;

/// An `r x c` matrix of small distinct values and `k` vectors of `c`, for the kernels' tests.
#[cfg(test)]
pub(crate) fn test_data<W: Weight>(r: usize, c: usize, k: usize) -> (Vec<W>, Vec<f32>) {
    let a = (0..r * c)
        .map(|i| W::from_f32(((i * 7919) % 97) as f32 / 97.0 - 0.5).unwrap())
        .collect();
    let x: Vec<f32> = (0..k * c).map(|i| (i as f32 * 0.37).sin()).collect();
    (a, x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use half::f16;

    fn matches_naive<W: Weight>() {
        let (r, c) = (37, 53);
        let (a, x) = test_data::<W>(r, c, 1);
        for t in [1, 2, 5] {
            let mut y = vec![0.0; r];
            matvec(&a, r, c, &x, &mut y, t);
            for (i, yi) in y.iter().enumerate() {
                let want: f64 = (0..c).map(|j| a[i * c + j].to_f32() as f64 * x[j] as f64).sum();
                assert!(
                    (*yi as f64 - want).abs() < 1e-5,
                    "{} {t} threads: row {i}: {yi} vs {want}",
                    W::NAME
                );
            }
        }
    }

    #[test]
    fn both_formats_match_a_naive_product() {
        matches_naive::<f32>();
        matches_naive::<f16>();
    }

    fn same_bits<W: Weight>() {
        // Big enough to use threads; odd sizes for every row and column remainder; more columns
        // than one kernel chunk.
        for (r, c) in [(4003, 37), (37, 53), (6, 8), (1, 1), (9, 17), (21, 9001)] {
            let k = 7;
            let (a, xs) = test_data::<W>(r, c, k);
            let mut alone = vec![0.0; k * r];
            for j in 0..k {
                matvec(&a, r, c, &xs[j * c..(j + 1) * c], &mut alone[j * r..(j + 1) * r], 1);
            }
            for (kk, t) in [(7, 1), (7, 2), (6, 3), (5, 3), (4, 2), (2, 1), (1, 2)] {
                let mut ys = vec![0.0; kk * r];
                matvecs(&a, r, c, &xs[..kk * c], kk, &mut ys, t);
                assert!(
                    ys.iter().zip(&alone).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{} {r}x{c}: {kk} vectors on {t} threads differ from one at a time",
                    W::NAME
                );
            }
        }
    }

    #[test]
    fn batches_and_thread_counts_give_the_same_bits() {
        same_bits::<f32>();
        same_bits::<f16>();
    }

    /// Two threads writing their row blocks of the shared output: just big enough to use
    /// threads, small enough for Miri (`tools/check/miri.sh`).
    #[test]
    fn threads_write_their_rows_soundly() {
        let (r, c, k) = (130, 512, 2);
        let (a, xs) = test_data::<f32>(r, c, k);
        let (mut one, mut two) = (vec![0.0; k * r], vec![0.0; k * r]);
        matvecs(&a, r, c, &xs, k, &mut one, 1);
        matvecs(&a, r, c, &xs, k, &mut two, 2);
        assert_eq!(one, two);
    }
}
