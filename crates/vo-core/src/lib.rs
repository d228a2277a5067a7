//! The bottom of the workspace: types the compute crates (vo-cnn, vo-lstm) and the file
//! layer (vo-io) share, with no files, processes or formats in them.
//!
//! - [`tensor`]: named f32 tensors ([`TensorMap`], with prefix views) the networks take
//!   their weights from.
//! - [`geometry`]: SE(3) poses in f64, the Euler convention, quaternions, relative motion.
//! - [`rng`]: SplitMix64, so seeds never change with a dependency.
//! - [`memory`]: buffers advised onto huge pages.
//! - [`isa`]: the instruction sets this CPU runs, detected once, `VO_ISA` to force one.

pub mod error;
pub mod geometry;
pub mod isa;
pub mod memory;
pub mod rng;
pub mod tensor;

pub use error::{Error, Result};
pub use geometry::{PoseVector, Se3};
pub use isa::Isa;
pub use tensor::{Tensor, TensorError, TensorMap};
