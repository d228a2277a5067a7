//! The DeepVO data layer: everything that knows about files, formats and coordinates.
//!
//! - [`geometry`] (from vo-core): SE(3) poses in f64, the Euler convention, quaternions.
//! - [`poses`]: KITTI and TUM pose files, read and written exactly.
//! - [`dataset`]: sequence directories, the KITTI odometry tree, camera directories.
//! - [`frame`]: decode, resize and normalise an image into a caller-provided CHW f32 slice.
//! - [`samples`]: sub-sequences and their relative-pose targets for training.
//! - [`tensors`], [`model`]: safetensors weights and the model directory (`config.json`).
//!
//! Compute crates (vo-cnn, vo-lstm) never see a path: they get the tensors this crate fills.

pub mod dataset;
pub mod digest;
pub mod error;
pub mod frame;
pub mod logging;
pub mod model;
pub mod poses;
pub mod samples;
pub mod tensors;

pub use error::{Error, Result};
/// Geometry, the RNG and huge-page buffers live in vo-core (the compute crates need them
/// without the file layer); here for the file layer's users.
pub use vo_core::{PoseVector, Se3, geometry, memory, rng};
