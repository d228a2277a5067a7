//! DeepVO's recurrent pose regressor: stacked LSTMs (PyTorch gate order i, f, g, o, both
//! biases) and a Linear(hidden → 6) head giving `[rx, ry, rz, tx, ty, tz]` per step.
//!
//! - [`PoseLstm::step`]: one feature in, one 6-vector out, state in an explicit, serialisable
//!   [`LstmState`] so a stage can persist it or hand it to its successor.
//! - [`PoseLstm::seq`]: T steps, each layer's input projection one pass over its weights.
//! - [`PoseLstm::to_weights`]: the same network with f16 matrices ([`Weight`]); a stage holds
//!   either as a [`PoseRegressor`].
//!
//! Tensors in, tensors out; weights from a [`vo_core::tensor::TensorMap`] with PyTorch names.

mod dot;
mod error;
mod lstm;
mod matvec;
mod regressor;
mod weights;

pub use error::{Error, Result};
pub use half::f16;
pub use lstm::{LstmLayer, LstmState, PoseLstm};
pub use regressor::PoseRegressor;
pub use weights::Weight;
