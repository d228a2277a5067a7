//! The 6-vector the network regresses for one step.

use super::{Se3, euler_from_matrix, matrix_from_euler};

/// Motion of frame k+1 in the camera frame of k: `[rx, ry, rz, tx, ty, tz]`, Euler angles
/// (radians, the [`crate::geometry`] convention) first, then translation (metres). The order
/// is DeepVO-pytorch's, so their weights emit exactly this.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PoseVector(pub [f64; 6]);

impl PoseVector {
    pub fn from_se3(rel: &Se3) -> Self {
        let a = euler_from_matrix(&rel.r);
        Self([a[0], a[1], a[2], rel.t[0], rel.t[1], rel.t[2]])
    }

    /// Exact inverse of [`PoseVector::from_se3`] for a proper rotation.
    pub fn to_se3(&self) -> Se3 {
        let v = &self.0;
        Se3::new(matrix_from_euler([v[0], v[1], v[2]]), [v[3], v[4], v[5]])
    }

    pub fn angles(&self) -> [f64; 3] {
        [self.0[0], self.0[1], self.0[2]]
    }

    pub fn translation(&self) -> [f64; 3] {
        [self.0[3], self.0[4], self.0[5]]
    }

    pub fn from_f32(v: &[f32; 6]) -> Self {
        Self(v.map(f64::from))
    }

    pub fn to_f32(&self) -> [f32; 6] {
        self.0.map(|x| x as f32)
    }
}
