//! What a CNN stage is given: one way of turning a stacked pair into the conv6 feature.
//! Implementations differ in arithmetic (im2col GEMM, Winograd, ...), not in what they mean;
//! each is checked against the independent onnxruntime graph and against the reference.

use crate::{Encoder, EncoderScratch, Result};

/// A pair encoder with its own scratch memory (allocated once, reused per frame).
pub trait PairEncoder: Send {
    /// The implementation's name as users select it (`--cnn-impl`).
    fn name(&self) -> &'static str;
    /// Floats of one stacked pair, `6 x H x W`.
    fn input_len(&self) -> usize;
    /// Conv6's `(C, H, W)`; the feature is that tensor flattened.
    fn feature_shape(&self) -> (usize, usize, usize);
    /// `pair` (6 x H x W) → `feature` (C·H·W) on `threads` threads.
    fn encode(&mut self, pair: &[f32], feature: &mut [f32], threads: usize) -> Result<()>;

    /// Another encoder of the same implementation and weights (shared, not copied) with its
    /// own scratch: pairs of a recorded sequence can then be computed at once, one per core,
    /// which two cores do faster than one pair on both (no barrier waits between them).
    fn fork(&self) -> Box<dyn PairEncoder>;

    fn feature_len(&self) -> usize {
        let (c, h, w) = self.feature_shape();
        c * h * w
    }
}

/// Tiled im2col + faer GEMM, layer by layer ([`Encoder::forward`]): the oracle of the others.
pub struct ReferenceEncoder {
    encoder: std::sync::Arc<Encoder>,
    scratch: EncoderScratch,
}

impl ReferenceEncoder {
    pub const NAME: &'static str = "reference";

    pub fn new(encoder: Encoder) -> Self {
        let scratch = encoder.scratch();
        Self {
            encoder: std::sync::Arc::new(encoder),
            scratch,
        }
    }

    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }
}

impl PairEncoder for ReferenceEncoder {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn input_len(&self) -> usize {
        self.encoder.input_len()
    }

    fn feature_shape(&self) -> (usize, usize, usize) {
        *self.encoder.shapes().last().expect("nine layers")
    }

    fn encode(&mut self, pair: &[f32], feature: &mut [f32], threads: usize) -> Result<()> {
        self.encoder.forward(pair, feature, &mut self.scratch, threads)
    }

    fn fork(&self) -> Box<dyn PairEncoder> {
        Box::new(Self {
            scratch: self.encoder.scratch(),
            encoder: self.encoder.clone(),
        })
    }
}
