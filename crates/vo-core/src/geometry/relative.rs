//! Relative motion by SE(3) composition, and its integration back to absolute poses.

use super::{PoseVector, Se3};

/// Pose of `b` expressed in the frame of `a`: `inv(a) · b`.
pub fn relative_pose(a: &Se3, b: &Se3) -> Se3 {
    a.affine_inverse().compose(b)
}

/// `n` absolute poses -> the `n - 1` motions between consecutive frames.
pub fn relative_poses(abs: &[Se3]) -> Vec<Se3> {
    abs.windows(2).map(|w| relative_pose(&w[0], &w[1])).collect()
}

/// `start` followed by `start · rel_0 · rel_1 ...`: full SE(3), every axis.
pub fn integrate(start: Se3, rel: &[Se3]) -> Vec<Se3> {
    let mut out = Vec::with_capacity(rel.len() + 1);
    let mut cur = start;
    out.push(cur);
    for r in rel {
        cur = cur.compose(r);
        out.push(cur);
    }
    out
}

/// Training targets of a run of absolute poses.
pub fn relative_vectors(abs: &[Se3]) -> Vec<PoseVector> {
    relative_poses(abs).iter().map(PoseVector::from_se3).collect()
}

/// Absolute trajectory from network outputs.
pub fn integrate_vectors(start: Se3, rel: &[PoseVector]) -> Vec<Se3> {
    let rel: Vec<Se3> = rel.iter().map(PoseVector::to_se3).collect();
    integrate(start, &rel)
}

#[cfg(test)]
mod tests {
    use super::super::{euler_from_matrix, matrix_from_euler};
    use super::*;
    use std::f64::consts::PI;

    /// A drive that turns through more than 2π of yaw with pitch and roll, the case where
    /// subtracting Euler angles or integrating yaw alone goes wrong.
    fn spiral(n: usize) -> Vec<Se3> {
        let mut poses = vec![Se3::IDENTITY];
        for k in 1..n {
            let f = k as f64;
            let step = PoseVector([0.02 * (f * 0.1).sin(), 0.09, 0.015 * (f * 0.07).cos(), 0.05, -0.01, 1.2]);
            let next = poses[k - 1].compose(&step.to_se3());
            poses.push(next);
        }
        poses
    }

    #[test]
    fn round_trip_through_vectors_over_full_turns() {
        let abs = spiral(200);
        // The heading really wraps: the forward axis points into every quadrant, and the
        // absolute Euler angles jump by ~2π somewhere (what breaks Euler subtraction).
        let quadrants: std::collections::HashSet<(bool, bool)> =
            abs.iter().map(|p| (p.r[0][2] > 0.0, p.r[2][2] > 0.0)).collect();
        assert_eq!(quadrants.len(), 4);
        let eul: Vec<[f64; 3]> = abs.iter().map(|p| euler_from_matrix(&p.r)).collect();
        assert!(
            eul.windows(2)
                .any(|w| (w[1][0] - w[0][0]).abs() > 5.0 || (w[1][2] - w[0][2]).abs() > 5.0)
        );
        let rel = relative_vectors(&abs);
        for v in &rel {
            assert!((v.0[1] - 0.09).abs() < 1e-12, "relative yaw stays small and exact");
        }
        let back = integrate_vectors(Se3::IDENTITY, &rel);
        for (a, b) in abs.iter().zip(&back) {
            assert!(a.max_abs_diff(b) < 1e-10, "{}", a.max_abs_diff(b));
        }
    }

    #[test]
    fn euler_subtraction_is_not_relative_motion() {
        // Guard against the known DeepVO-pytorch mistake: with roll and pitch present, the
        // difference of absolute Euler angles differs from the relative rotation's angles.
        let a = Se3::new(matrix_from_euler([0.3, 1.2, -0.4]), [0.0; 3]);
        let b = Se3::new(matrix_from_euler([0.35, 1.3, -0.3]), [0.0; 3]);
        let rel = PoseVector::from_se3(&relative_pose(&a, &b));
        let naive = [0.05, 0.1, 0.1];
        let diff: f64 = rel.angles().iter().zip(naive).map(|(x, y)| (x - y).abs()).sum();
        assert!(diff > 1e-2, "{rel:?}");
        assert!(a.compose(&rel.to_se3()).max_abs_diff(&b) < 1e-14);
    }

    #[test]
    fn translation_is_in_the_previous_camera_frame() {
        // Camera turned 90° left (yaw -π/2) then moved 1 m forward along its own z axis.
        let a = Se3::new(matrix_from_euler([0.0, -PI / 2.0, 0.0]), [5.0, 0.0, 5.0]);
        let b = Se3::new(a.r, [4.0, 0.0, 5.0]);
        let v = PoseVector::from_se3(&relative_pose(&a, &b));
        assert!((v.0[5] - 1.0).abs() < 1e-12 && v.0[3].abs() < 1e-12, "{v:?}");
    }
}
