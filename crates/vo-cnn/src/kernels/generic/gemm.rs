//! The portable micro-kernel: plain loops the compiler vectorises for whatever it targets.
//! The oracle of the others.

use crate::kernels::gemm::{MR, NR, Tile};

/// # Safety
/// `t.c` must be valid for `t.rows` rows of `t.cols` columns at stride `t.ldc`.
pub(crate) unsafe fn tile(t: &Tile<'_>) {
    let mut acc = [[0.0f32; 3 * NR]; MR];
    if t.accumulate {
        for (r, row) in acc.iter_mut().enumerate().take(t.rows) {
            // SAFETY: as below.
            let c = unsafe { std::slice::from_raw_parts(t.c.add(r * t.ldc), t.cols) };
            row[..t.cols].copy_from_slice(c);
        }
    }
    for kk in 0..t.kc {
        let a = &t.a[kk * MR..(kk + 1) * MR];
        for q in 0..t.np {
            let b = &t.b[q][kk * NR..(kk + 1) * NR];
            for (r, row) in acc.iter_mut().enumerate() {
                for (j, v) in row[q * NR..(q + 1) * NR].iter_mut().enumerate() {
                    *v += a[r] * b[j];
                }
            }
        }
    }
    for (r, row) in acc.iter().enumerate().take(t.rows) {
        // SAFETY: row r < t.rows, t.cols columns: inside the caller's C.
        let out = unsafe { std::slice::from_raw_parts_mut(t.c.add(r * t.ldc), t.cols) };
        for (o, v) in out.iter_mut().zip(row) {
            let mut x = *v;
            if let Some((bias, act)) = t.epi {
                x = act.apply(x + bias[r]);
            }
            *o = x;
        }
    }
}
