//! The phased row in plain Rust.

use crate::kernels::phased::Row;

/// The portable twin of both kernels, the oracle their property tests hold them to: per
/// output, one fused multiply-add per tap from zero in the kernels' order (ci, ky, kx), then
/// the bias and the activation, so a kernel that keeps that order gives its bits. Writes
/// `out[c · plane_out + x]` for the block's `cos` channels and `ow` pixels; `block` is the
/// weights' channels per tap (`CO` or `CO_WIDE`).
pub fn row_portable(r: &Row<'_>, block: usize, out: &mut [f32], plane_out: usize) {
    let plane = r.ph * r.pw;
    for c in 0..r.cos {
        for x in 0..r.ow {
            let mut acc = 0.0f32;
            for ci in 0..r.cin {
                for ky in 0..r.k {
                    for kx in 0..r.k {
                        let at = ((ci * 2 + ky % 2) * 2 + kx % 2) * plane + (r.y + ky / 2) * r.pw + x + kx / 2;
                        let w = r.weights[((ci * r.k + ky) * r.k + kx) * block + c];
                        acc = w.mul_add(r.planes[at], acc);
                    }
                }
            }
            out[c * plane_out + x] = r.act.apply(acc + r.bias[c]);
        }
    }
}
