//! Rigid-body geometry in f64.
//!
//! Conventions (KITTI): a pose is camera-to-world, camera x right, y down, z forward. Relative
//! motion from frame k to k+1 is `inv(T_k) · T_{k+1}`, never a difference of Euler angles.

mod axes;
mod euler;
pub mod mat3;
mod pose_vector;
mod quat;
mod relative;
mod se3;

pub use axes::Axes;
pub use euler::{euler_from_matrix, matrix_from_euler};
pub use mat3::Mat3;
pub use pose_vector::PoseVector;
pub use quat::Quat;
pub use relative::{integrate, integrate_vectors, relative_pose, relative_poses, relative_vectors};
pub use se3::Se3;
