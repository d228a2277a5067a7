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

/// Encodes `pairs[i]` into `features[i]`, the pairs apart: each encoder (one thread each;
/// forks of one another) takes the next pair nobody has taken, so a core that another thread
/// or process shares does fewer instead of keeping the other waiting. The features are the
/// bits each pair gets alone; the first error is returned.
pub fn encode_apart(
    encoders: &[std::sync::Mutex<Box<dyn PairEncoder>>],
    pairs: &[&[f32]],
    features: Vec<&mut [f32]>,
) -> Result<()> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    assert_eq!(pairs.len(), features.len(), "a feature per pair");
    let outs: Vec<std::sync::Mutex<&mut [f32]>> = features.into_iter().map(std::sync::Mutex::new).collect();
    let failed = std::sync::Mutex::new(None);
    let next = AtomicUsize::new(0);
    let workers = encoders.len().min(pairs.len());
    vo_threads::run(workers, &|t| {
        let mut enc = encoders[t].lock().expect("encoder");
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= pairs.len() {
                return;
            }
            let mut out = outs[i].lock().expect("feature");
            if let Err(e) = enc.encode(pairs[i], &mut out, 1) {
                failed.lock().expect("error").get_or_insert(e);
                next.store(pairs.len(), Ordering::Relaxed);
                return;
            }
        }
    });
    failed.into_inner().expect("error").map_or(Ok(()), Err)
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
