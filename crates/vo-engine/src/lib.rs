//! The DeepVO network in one process, the layer every path stands on.
//!
//! - [`model`]: [`DeepVo`] (encoder + LSTM from a model directory), or only the part a
//!   pipeline stage runs ([`load_encoder`], [`load_lstm`]).
//! - [`impls`]: the implementations a user chooses by name ([`CnnImpl`], [`LstmImpl`]).
//! - [`stream`]: pairing consecutive frames ([`Pairing`]), chaining poses ([`next_pose`]) and
//!   the whole stateful stream ([`Stream`]); the pipeline's stages use the same pieces, so the
//!   in-process and multi-process paths compute the same numbers.
//! - [`offline`]: a recorded folder to a trajectory (`vo-infer`).
//! - [`import`]: the config for weights trained elsewhere (`vo-model import`).
//!
//! No IPC and no processes: those are vo-daemon's.

pub mod apart;
pub mod error;
pub mod impls;
pub mod import;
pub mod model;
pub mod offline;
pub mod stream;

pub use error::{Error, Result};
pub use impls::{CnnImpl, LstmImpl};
pub use model::{DeepVo, is_encoder_tensor, is_lstm_tensor, load_encoder, load_lstm};
pub use stream::{Pairing, Step, Stream, next_pose};
pub use vo_cnn::{Pair, PairEncoder, encode_apart};
pub use vo_lstm::PoseRegressor;
