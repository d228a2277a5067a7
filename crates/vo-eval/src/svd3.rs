//! 3 x 3 SVD by one-sided Jacobi (Hestenes): accurate to rounding, no dependency.

use vo_io::geometry::Mat3;

/// `a = u · diag(s) · vᵀ` with `s` descending and non-negative, `u`, `v` orthogonal.
pub fn svd3(a: &Mat3) -> (Mat3, [f64; 3], Mat3) {
    let mut w = *a;
    let mut v = vo_io::geometry::mat3::IDENTITY;
    for _ in 0..64 {
        let mut rotated = false;
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
            for row in &w {
                alpha += row[p] * row[p];
                beta += row[q] * row[q];
                gamma += row[p] * row[q];
            }
            if gamma == 0.0 || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                continue;
            }
            rotated = true;
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
            let t = if zeta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = c * t;
            for m in [&mut w, &mut v] {
                for row in m.iter_mut() {
                    let (xp, xq) = (row[p], row[q]);
                    row[p] = c * xp - s * xq;
                    row[q] = s * xp + c * xq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let norms: [f64; 3] = std::array::from_fn(|j| (w[0][j] * w[0][j] + w[1][j] * w[1][j] + w[2][j] * w[2][j]).sqrt());
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| norms[j].partial_cmp(&norms[i]).expect("finite"));
    let mut u = [[0.0; 3]; 3];
    let mut vs = [[0.0; 3]; 3];
    let mut s = [0.0; 3];
    for (k, &j) in order.iter().enumerate() {
        s[k] = norms[j];
        for i in 0..3 {
            vs[i][k] = v[i][j];
            u[i][k] = if norms[j] > 0.0 { w[i][j] / norms[j] } else { 0.0 };
        }
    }
    // Columns of u for (numerically) zero singular values are completed orthonormally.
    let tiny = f64::EPSILON * 16.0 * s[0].max(f64::MIN_POSITIVE);
    let col = |m: &Mat3, k: usize| [m[0][k], m[1][k], m[2][k]];
    if s[1] <= tiny {
        let u0 = col(&u, 0);
        let pick = if u0[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let u1 = normalize(cross(&u0, &pick));
        for i in 0..3 {
            u[i][1] = u1[i];
        }
    }
    if s[2] <= tiny {
        let u2 = normalize(cross(&col(&u, 0), &col(&u, 1)));
        for i in 0..3 {
            u[i][2] = u2[i];
        }
    }
    (u, s, vs)
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::mat3::{max_abs_diff, mul, transpose};

    fn recompose(u: &Mat3, s: &[f64; 3], v: &Mat3) -> Mat3 {
        let d = [[s[0], 0.0, 0.0], [0.0, s[1], 0.0], [0.0, 0.0, s[2]]];
        mul(&mul(u, &d), &transpose(v))
    }

    #[test]
    fn reconstructs_full_and_rank_deficient_matrices() {
        let cases: [Mat3; 4] = [
            [[2.0, -1.0, 0.3], [0.5, 4.0, 1.0], [1.5, 0.2, -3.0]],
            [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [-1.0, 0.5, 2.0]],
            [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 6.0, 9.0]],
            [[0.0; 3]; 3],
        ];
        for a in cases {
            let (u, s, v) = svd3(&a);
            assert!(max_abs_diff(&recompose(&u, &s, &v), &a) < 1e-13, "{a:?}");
            assert!(s[0] >= s[1] && s[1] >= s[2] && s[2] >= 0.0);
            if s[0] > 0.0 {
                assert!(max_abs_diff(&mul(&transpose(&u), &u), &vo_io::geometry::mat3::IDENTITY) < 1e-13);
            }
            assert!(max_abs_diff(&mul(&transpose(&v), &v), &vo_io::geometry::mat3::IDENTITY) < 1e-13);
        }
    }
}
