//! SE(3) as a rotation matrix plus translation.

use super::mat3::{self, Mat3};

/// A rigid transform `x -> R x + t` (camera-to-world for a pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    pub r: Mat3,
    pub t: [f64; 3],
}

impl Default for Se3 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Se3 {
    pub const IDENTITY: Se3 = Se3 {
        r: mat3::IDENTITY,
        t: [0.0; 3],
    };

    pub fn new(r: Mat3, t: [f64; 3]) -> Self {
        Self { r, t }
    }

    /// From the 12 values of a KITTI row: the 3 x 4 matrix `[R | t]`, row-major.
    pub fn from_kitti_row(v: &[f64; 12]) -> Self {
        Self {
            r: [[v[0], v[1], v[2]], [v[4], v[5], v[6]], [v[8], v[9], v[10]]],
            t: [v[3], v[7], v[11]],
        }
    }

    pub fn to_kitti_row(&self) -> [f64; 12] {
        let (r, t) = (&self.r, &self.t);
        [
            r[0][0], r[0][1], r[0][2], t[0], r[1][0], r[1][1], r[1][2], t[1], r[2][0], r[2][1], r[2][2], t[2],
        ]
    }

    /// `self · other`: apply `other` first.
    pub fn compose(&self, other: &Se3) -> Se3 {
        let r = mat3::mul(&self.r, &other.r);
        let rt = mat3::mul_vec(&self.r, &other.t);
        Se3 {
            r,
            t: [rt[0] + self.t[0], rt[1] + self.t[1], rt[2] + self.t[2]],
        }
    }

    /// Rigid inverse `[Rᵀ | -Rᵀ t]`, what evo and most tools use.
    pub fn inverse(&self) -> Se3 {
        let rt = mat3::transpose(&self.r);
        let t = mat3::mul_vec(&rt, &self.t);
        Se3 {
            r: rt,
            t: [-t[0], -t[1], -t[2]],
        }
    }

    /// Exact inverse of the affine map (adjugate). Pose files print rotations to ~7 digits, so
    /// their R is orthonormal only to ~1e-7; this inverse keeps `a · inv(a) · b == b` to
    /// rounding, which the KITTI devkit (a general matrix inverse) relies on too.
    /// Falls back to the rigid inverse for a singular R.
    pub fn affine_inverse(&self) -> Se3 {
        let Some(ri) = mat3::inverse(&self.r) else {
            return self.inverse();
        };
        let t = mat3::mul_vec(&ri, &self.t);
        Se3 {
            r: ri,
            t: [-t[0], -t[1], -t[2]],
        }
    }

    pub fn transform_point(&self, p: &[f64; 3]) -> [f64; 3] {
        let q = mat3::mul_vec(&self.r, p);
        [q[0] + self.t[0], q[1] + self.t[1], q[2] + self.t[2]]
    }

    /// Rotation angle in radians, `acos(clamp((tr R - 1) / 2))` as the KITTI devkit computes it.
    pub fn rotation_angle(&self) -> f64 {
        ((mat3::trace(&self.r) - 1.0) * 0.5).clamp(-1.0, 1.0).acos()
    }

    pub fn translation_norm(&self) -> f64 {
        let t = &self.t;
        (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()
    }

    pub fn is_finite(&self) -> bool {
        self.t.iter().chain(self.r.iter().flatten()).all(|v| v.is_finite())
    }

    /// Largest absolute difference over the 12 entries.
    pub fn max_abs_diff(&self, other: &Se3) -> f64 {
        let a = self.to_kitti_row();
        let b = other.to_kitti_row();
        a.iter().zip(b.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }
}

impl std::ops::Mul for Se3 {
    type Output = Se3;
    fn mul(self, rhs: Se3) -> Se3 {
        self.compose(&rhs)
    }
}

impl std::ops::Mul for &Se3 {
    type Output = Se3;
    fn mul(self, rhs: &Se3) -> Se3 {
        self.compose(rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::matrix_from_euler;

    fn sample(i: u32) -> Se3 {
        let f = i as f64;
        Se3::new(
            matrix_from_euler([0.3 * f - 1.0, 0.7 - 0.2 * f, 2.0 * f.sin()]),
            [f, -2.0 * f, 0.5 + f * f],
        )
    }

    #[test]
    fn identities() {
        for i in 0..6 {
            let a = sample(i);
            let b = sample(i + 3);
            let c = sample(i + 7);
            assert!((a * a.inverse()).max_abs_diff(&Se3::IDENTITY) < 1e-13);
            assert!((a.inverse() * a).max_abs_diff(&Se3::IDENTITY) < 1e-13);
            assert!((a * Se3::IDENTITY).max_abs_diff(&a) == 0.0);
            assert!(((a * b) * c).max_abs_diff(&(a * (b * c))) < 1e-12);
            assert!((a * b).inverse().max_abs_diff(&(b.inverse() * a.inverse())) < 1e-12);
            assert!(a.affine_inverse().max_abs_diff(&a.inverse()) < 1e-13);
            let p = [0.3, -4.0, 12.0];
            let q = (a * b).transform_point(&p);
            let q2 = a.transform_point(&b.transform_point(&p));
            assert!(q.iter().zip(q2).all(|(x, y)| (x - y).abs() < 1e-12));
        }
    }

    #[test]
    fn kitti_row_round_trip_and_angle() {
        let a = sample(4);
        assert_eq!(Se3::from_kitti_row(&a.to_kitti_row()), a);
        let yaw = Se3::new(matrix_from_euler([0.0, 0.25, 0.0]), [3.0, 4.0, 0.0]);
        assert!((yaw.rotation_angle() - 0.25).abs() < 1e-12);
        assert_eq!(yaw.translation_norm(), 5.0);
    }
}
