//! DeepVO's recurrent pose regressor: stacked LSTMs (PyTorch gate order i, f, g, o, both
//! biases) and a Linear(hidden → 6) head giving `[rx, ry, rz, tx, ty, tz]` per step.
//!
//! - [`PoseLstm::step`]: one feature in, one 6-vector out, state in an explicit, serialisable
//!   [`LstmState`] so a stage can persist it or hand it to its successor.
//! - [`PoseLstm::seq`]: T steps whose input projection is one matrix product.
//!
//! Tensors in, tensors out; weights from a [`vo_io::tensors::TensorMap`] with PyTorch names.

mod error;
mod lstm;
mod matvec;

pub use error::{Error, Result};
pub use lstm::{LstmLayer, LstmState, PoseLstm};
