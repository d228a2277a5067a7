//! The KITTI devkit's arithmetic, operation by operation (`evaluate_odometry.cpp` and the
//! parts of its `matrix.cpp` it uses): poses and their products and inverses in f64 (its
//! `Matrix` is double, inverted by Gauss-Jordan elimination with full pivoting), everything
//! after them in f32 (its errors, lengths and speeds are `float`, its angle is `acosf` of a
//! float). This is what the published tables were computed with, so it is vo-eval's default;
//! [`crate::kitti::Arithmetic::Precise`] keeps every digit instead.

use vo_io::Se3;

pub type Mat4 = [[f64; 4]; 4];

/// A pose as the devkit's 4 x 4 matrix (last row 0 0 0 1).
pub fn mat4(p: &Se3) -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().take(3).enumerate() {
        row[..3].copy_from_slice(&p.r[i]);
        row[3] = p.t[i];
    }
    m[3][3] = 1.0;
    m
}

/// `C = A · B`, each entry summed from zero over k in order.
pub fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

/// Gauss-Jordan elimination with full pivoting (the devkit's `Matrix::inv` → `solve`): the
/// last of equal pivots wins, rows are swapped in place, and only the eliminated matrix's
/// columns are unscrambled, so the result is the right-hand side `B`.
pub fn inv(m: &Mat4) -> Option<Mat4> {
    let mut a = *m;
    let mut b = [[0.0; 4]; 4];
    for (i, row) in b.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut ipiv = [0u8; 4];
    for _ in 0..4 {
        let (mut big, mut irow, mut icol) = (0.0f64, 0, 0);
        for j in 0..4 {
            if ipiv[j] != 1 {
                for k in 0..4 {
                    if ipiv[k] == 0 && a[j][k].abs() >= big {
                        (big, irow, icol) = (a[j][k].abs(), j, k);
                    }
                }
            }
        }
        ipiv[icol] += 1;
        if irow != icol {
            a.swap(irow, icol);
            b.swap(irow, icol);
        }
        if a[icol][icol].abs() < 1e-20 {
            return None;
        }
        let pivinv = 1.0 / a[icol][icol];
        a[icol][icol] = 1.0;
        a[icol].iter_mut().for_each(|v| *v *= pivinv);
        b[icol].iter_mut().for_each(|v| *v *= pivinv);
        for ll in 0..4 {
            if ll != icol {
                let dum = a[ll][icol];
                a[ll][icol] = 0.0;
                for l in 0..4 {
                    a[ll][l] -= a[icol][l] * dum;
                    b[ll][l] -= b[icol][l] * dum;
                }
            }
        }
    }
    Some(b)
}

/// `acos(clamp(0.5 (a + b + c − 1)))` with the trace in f32 and the angle from `acosf`.
pub fn rotation_error(e: &Mat4) -> f32 {
    let (a, b, c) = (e[0][0] as f32, e[1][1] as f32, e[2][2] as f32);
    let d = (0.5 * ((a + b + c) as f64 - 1.0)) as f32;
    // std::max(std::min(d, 1.0f), -1.0f): the same as clamp, NaN included.
    d.clamp(-1.0, 1.0).acos()
}

pub fn translation_error(e: &Mat4) -> f32 {
    let (dx, dy, dz) = (e[0][3] as f32, e[1][3] as f32, e[2][3] as f32);
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// The relative error pose of one segment: `inv(inv(P_f) P_l) · inv(G_f) G_l`.
pub fn segment_error(gt: (&Se3, &Se3), est: (&Se3, &Se3)) -> Option<Mat4> {
    let d_gt = mul(&inv(&mat4(gt.0))?, &mat4(gt.1));
    let d_est = mul(&inv(&mat4(est.0))?, &mat4(est.1));
    Some(mul(&inv(&d_est)?, &d_gt))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_a_pose_is_its_inverse() {
        let p = vo_io::geometry::PoseVector([0.3, -1.2, 0.7, 4.0, -2.0, 9.5]).to_se3();
        let m = mat4(&p);
        let i = inv(&m).unwrap();
        let id = mul(&m, &i);
        for (r, row) in id.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-14, "{id:?}");
            }
        }
        assert!(inv(&[[0.0; 4]; 4]).is_none());
    }
}
