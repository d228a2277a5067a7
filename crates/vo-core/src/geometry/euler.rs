//! The one Euler convention of the workspace, shared with DeepVO-pytorch's `helper.py`:
//! angles `(x, y, z)` in radians with `R = Rz(z) · Ry(y) · Rx(x)` (rotate about the fixed x axis
//! first, then y, then z). In the KITTI camera frame (y down) the car's yaw is the y angle.
//! Canonical range: x, z in (-π, π], y in [-π/2, π/2].

use super::mat3::Mat3;

pub fn matrix_from_euler(a: [f64; 3]) -> Mat3 {
    let (sx, cx) = a[0].sin_cos();
    let (sy, cy) = a[1].sin_cos();
    let (sz, cz) = a[2].sin_cos();
    [
        [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
        [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
        [-sy, cy * sx, cy * cx],
    ]
}

/// Inverse of [`matrix_from_euler`]. z comes from the first column; x and y then come from
/// `Rz(z)ᵀ · R = Ry · Rx`, which stays well conditioned at gimbal lock (|y| = π/2, where only
/// x ∓ z is defined and z = 0 is chosen).
pub fn euler_from_matrix(r: &Mat3) -> [f64; 3] {
    let z = if r[1][0] == 0.0 && r[0][0] == 0.0 {
        0.0
    } else {
        r[1][0].atan2(r[0][0])
    };
    let (sz, cz) = z.sin_cos();
    // Rows of M = Rz(z)ᵀ R that we need: M00 = cy, M11 = cx, M12 = -sx, M20 = -sy.
    let m00 = cz * r[0][0] + sz * r[1][0];
    let m11 = -sz * r[0][1] + cz * r[1][1];
    let m12 = -sz * r[0][2] + cz * r[1][2];
    let y = (-r[2][0]).atan2(m00);
    let x = (-m12).atan2(m11);
    [x, y, z]
}

#[cfg(test)]
mod tests {
    use super::super::mat3::max_abs_diff;
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn wrap(a: f64) -> f64 {
        let w = (a + PI).rem_euclid(2.0 * PI) - PI;
        if w <= -PI { w + 2.0 * PI } else { w }
    }

    fn angle_close(a: f64, b: f64, tol: f64) -> bool {
        wrap(a - b).abs() < tol
    }

    #[test]
    fn axes_match_the_documented_convention() {
        let yaw = matrix_from_euler([0.0, 0.3, 0.0]);
        // A positive y rotation turns the camera's forward axis (z) towards +x.
        assert!((yaw[0][2] - 0.3f64.sin()).abs() < 1e-15);
        let rx = matrix_from_euler([0.2, 0.0, 0.0]);
        assert!((rx[2][1] - 0.2f64.sin()).abs() < 1e-15);
        let rz = matrix_from_euler([0.0, 0.0, 0.2]);
        assert!((rz[1][0] - 0.2f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn round_trip_over_the_whole_range() {
        let n = 41;
        let mut worst_angle: f64 = 0.0;
        let mut worst_matrix: f64 = 0.0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    // Includes exactly ±π for x and z and values within 1e-9 of them.
                    let x = -PI + 2.0 * PI * i as f64 / (n - 1) as f64;
                    let y = -FRAC_PI_2 + 1e-3 + (PI - 2e-3) * j as f64 / (n - 1) as f64;
                    let z = -PI + 2.0 * PI * k as f64 / (n - 1) as f64 - 1e-9;
                    let r = matrix_from_euler([x, y, z]);
                    let e = euler_from_matrix(&r);
                    for (a, b) in e.iter().zip([x, y, z]) {
                        worst_angle = worst_angle.max(wrap(a - b).abs());
                    }
                    assert!(e[1].abs() <= FRAC_PI_2 && e[0].abs() <= PI && e[2].abs() <= PI);
                    worst_matrix = worst_matrix.max(max_abs_diff(&matrix_from_euler(e), &r));
                }
            }
        }
        assert!(worst_angle < 1e-11, "angle error {worst_angle}");
        assert!(worst_matrix < 1e-14, "matrix error {worst_matrix}");
    }

    #[test]
    fn near_and_at_gimbal_lock_the_matrix_round_trips() {
        for &dy in &[0.0, 1e-15, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3] {
            for sign in [-1.0, 1.0] {
                for &(x, z) in &[(0.4, -1.2), (3.0, 2.9), (-PI, PI), (0.0, 0.0)] {
                    let y = sign * (FRAC_PI_2 - dy);
                    let r = matrix_from_euler([x, y, z]);
                    let e = euler_from_matrix(&r);
                    let err = max_abs_diff(&matrix_from_euler(e), &r);
                    assert!(err < 1e-14, "dy {dy} x {x} z {z}: {err}");
                    assert!(angle_close(e[1], y, 1e-7) || dy < 1e-6);
                }
            }
        }
    }

    #[test]
    fn small_relative_rotations_are_exact_where_training_lives() {
        // Relative rotations between frames are small; angles there must be exact to rounding.
        for &a in &[1e-12, 1e-6, 1e-3, 0.05] {
            let e = euler_from_matrix(&matrix_from_euler([a, -2.0 * a, 0.5 * a]));
            assert!((e[0] - a).abs() < 1e-16 + 1e-13 * a);
            assert!((e[1] + 2.0 * a).abs() < 1e-16 + 1e-13 * a);
            assert!((e[2] - 0.5 * a).abs() < 1e-16 + 1e-13 * a);
        }
    }
}
