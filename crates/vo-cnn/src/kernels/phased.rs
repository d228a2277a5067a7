//! Direct convolution of one output row on the input's stride phases: the row's shape and
//! blocks here, the kernels in their ISA's folder: AVX-512 vectorised over output channels
//! ([`row_channels_avx512`]: 6 pixels x 64 channels), AVX2 over pixels ([`row_avx2`]: 16
//! pixels x 4 channels per pass), and their portable twin [`row_portable`]. For layers with
//! few input channels (conv1: 6 x 7 x 7 = 294 multiply-adds per output), where im2col would
//! spend longer gathering a column than the GEMM spends on it.
//!
//! The phases: a stride-2 convolution reads padded input `(2y + ky, 2x + kx)`, which is row
//! `y + ky/2`, column `x + kx/2` of the phase plane `(ky % 2, kx % 2)`: contiguous in `x`.

use super::Activation;
pub use super::generic::phased::row_portable;
#[cfg(target_arch = "x86_64")]
pub use super::x86_64::{avx2::phased::row_avx2, avx512::phased::row_channels_avx512};

/// Output channels per block.
pub const CO: usize = 8;
/// The planes' margin past a row's last output: up to four 16-lane vectors per step.
pub const PX: usize = 64;

/// One row of one output-channel block.
pub struct Row<'a> {
    /// Phase planes `[ci][py][px]`, each `ph x pw`, zero outside the input.
    pub planes: &'a [f32],
    pub ph: usize,
    pub pw: usize,
    pub cin: usize,
    pub k: usize,
    /// This block's weights, `[ci][ky][kx][block]`.
    pub weights: &'a [f32],
    /// This block's biases, zero past `cos` (as many as the kernel's block has channels).
    pub bias: &'a [f32],
    /// Output channels of this block that exist (the last block may have fewer).
    pub cos: usize,
    pub act: Activation,
    pub y: usize,
    pub ow: usize,
}

/// Output channels per block of [`row_channels_avx512`]: four vectors of 16.
pub const CO_WIDE: usize = 64;

/// Floats of [`row_channels_avx512`]'s row buffer for `ow` output pixels.
pub fn channels_buf_len(ow: usize) -> usize {
    (ow.div_ceil(16) * 16).max(ow.div_ceil(6) * 6) * CO_WIDE
}
