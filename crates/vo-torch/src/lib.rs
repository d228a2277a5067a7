//! The state dict of a PyTorch checkpoint (`torch.save`) in Rust: both file layouts, enough of
//! pickle to rebuild the dict of tensors, and nothing in a pickle ever executed.
//!
//! [`parse`] takes the file's bytes and returns its tensors as f32 (f16, bf16, f64 and integer
//! storages converted), under their state-dict names.

pub mod checkpoint;
pub mod error;
pub mod pickle;
mod zip;

pub use checkpoint::{Checkpoint, Format, parse};
pub use error::{Error, Result};
