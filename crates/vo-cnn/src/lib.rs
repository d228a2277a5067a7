//! DeepVO's convolutional encoder (paper Table I) on faer.
//!
//! Tensors in, tensors out: a stacked pair `6 x H x W` (CHW f32; two frames where they lie,
//! [`Pair`]) becomes the flattened conv6 feature (C, H, W order, as PyTorch's `.view`). Weights
//! come from a [`vo_core::tensor::TensorMap`] with DeepVO-pytorch state-dict names; BatchNorm is folded into the convolutions at load.
//! No files, no IPC, no thread pool: the caller passes the thread count, and vo-engine the
//! [`EncoderConfig`] it derives from a model's `config.json`.
//!
//! Convolution = tiled im2col + faer GEMM with a fused bias/activation epilogue ([`conv`]).

pub mod bf16;
pub mod chw;
pub mod conv;
pub mod encoder;
pub mod error;
pub mod fast;
pub mod kernels;
pub mod pair;
pub mod pair_encoder;
pub mod table;

pub use bf16::Bf16Encoder;
pub use chw::{ChwMut, ChwRef};
pub use conv::{Activation, Conv2d, ConvScratch};
pub use encoder::{ConvStyle, Encoder, EncoderConfig, EncoderScratch};
pub use error::{Error, Result};
pub use fast::FastEncoder;
pub use pair::Pair;
pub use pair_encoder::{PairEncoder, ReferenceEncoder, encode_apart};
pub use table::{
    ConvSpec, TABLE_I, TABLE_I_CHANNELS, feature_len, feature_len_with, flops, flops_with, layer_shapes,
    layer_shapes_with,
};
