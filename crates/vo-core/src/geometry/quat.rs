//! Unit quaternions for TUM files (stored there as `qx qy qz qw`).

use super::mat3::Mat3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Quat {
    pub fn norm(&self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    pub fn normalized(&self) -> Quat {
        let n = self.norm();
        Quat {
            w: self.w / n,
            x: self.x / n,
            y: self.y / n,
            z: self.z / n,
        }
    }

    /// Rotation matrix of the normalised quaternion.
    pub fn to_matrix(&self) -> Mat3 {
        let Quat { w, x, y, z } = self.normalized();
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    /// Shepperd's method (branch on the largest diagonal term); w >= 0 on output.
    pub fn from_matrix(m: &Mat3) -> Quat {
        let tr = m[0][0] + m[1][1] + m[2][2];
        let q = if tr > 0.0 {
            let s = (tr + 1.0).sqrt() * 2.0;
            Quat {
                w: 0.25 * s,
                x: (m[2][1] - m[1][2]) / s,
                y: (m[0][2] - m[2][0]) / s,
                z: (m[1][0] - m[0][1]) / s,
            }
        } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
            Quat {
                w: (m[2][1] - m[1][2]) / s,
                x: 0.25 * s,
                y: (m[0][1] + m[1][0]) / s,
                z: (m[0][2] + m[2][0]) / s,
            }
        } else if m[1][1] > m[2][2] {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
            Quat {
                w: (m[0][2] - m[2][0]) / s,
                x: (m[0][1] + m[1][0]) / s,
                y: 0.25 * s,
                z: (m[1][2] + m[2][1]) / s,
            }
        } else {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
            Quat {
                w: (m[1][0] - m[0][1]) / s,
                x: (m[0][2] + m[2][0]) / s,
                y: (m[1][2] + m[2][1]) / s,
                z: 0.25 * s,
            }
        };
        let q = q.normalized();
        if q.w < 0.0 {
            Quat {
                w: -q.w,
                x: -q.x,
                y: -q.y,
                z: -q.z,
            }
        } else {
            q
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{mat3::max_abs_diff, matrix_from_euler};
    use super::*;

    #[test]
    fn matrix_round_trip_all_branches() {
        for &(x, y, z) in &[
            (0.1, 0.2, 0.3),
            (3.1, 0.0, 0.0),
            (0.0, 1.5, 3.0),
            (0.0, 0.0, 3.1),
            (-2.0, -1.2, 2.5),
            (3.13, 0.0, 3.12),
        ] {
            let r = matrix_from_euler([x, y, z]);
            let q = Quat::from_matrix(&r);
            assert!((q.norm() - 1.0).abs() < 1e-15);
            assert!(max_abs_diff(&q.to_matrix(), &r) < 1e-14, "{x} {y} {z}");
        }
    }

    #[test]
    fn known_quaternion() {
        // 90 degrees about z.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = Quat {
            w: h,
            x: 0.0,
            y: 0.0,
            z: h,
        };
        let m = q.to_matrix();
        assert!(max_abs_diff(&m, &[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) < 1e-15);
    }
}
