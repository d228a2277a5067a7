//! What a CNN stage is given: one way of turning a stacked pair into the conv6 feature.
//! Implementations differ in arithmetic (im2col GEMM, Winograd, ...), not in what they mean;
//! each is checked against the independent onnxruntime graph and against the reference.

use crate::{Encoder, EncoderScratch, Pair, Result};

/// A pair encoder with its own scratch memory (allocated once, reused per frame).
pub trait PairEncoder: Send {
    /// The implementation's name as users select it (`--cnn-impl`).
    fn name(&self) -> &'static str;
    /// Floats of one pair, `6 x H x W` (two frames of `3 x H x W`).
    fn input_len(&self) -> usize;
    /// Conv6's `(C, H, W)`; the feature is that tensor flattened.
    fn feature_shape(&self) -> (usize, usize, usize);
    /// `pair` (6 x H x W) → `feature` (C·H·W) on `threads` threads.
    fn encode(&mut self, pair: Pair<'_>, feature: &mut [f32], threads: usize) -> Result<()>;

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
    pairs: &[Pair<'_>],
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

    fn encode(&mut self, pair: Pair<'_>, feature: &mut [f32], threads: usize) -> Result<()> {
        self.encoder.forward(pair, feature, &mut self.scratch, threads)
    }

    fn fork(&self) -> Box<dyn PairEncoder> {
        Box::new(Self {
            scratch: self.encoder.scratch(),
            encoder: self.encoder.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::bf16::Bf16Kernel;
    use crate::{Bf16Encoder, ConvStyle, EncoderConfig, FastEncoder, TABLE_I_CHANNELS};
    use vo_io::rng::SplitMix64;
    use vo_io::tensors::TensorMap;

    /// Two frames in buffers of their own give the bits of the same frames in one buffer, for
    /// every implementation (conv1 reads each frame where it lies).
    #[test]
    fn a_pair_of_two_buffers_is_the_stacked_pair() {
        let mut cfg = EncoderConfig::new(ConvStyle::Biased, 64, 96);
        cfg.channels = TABLE_I_CHANNELS.map(|c| c / 8);
        let (mut t, mut rng) = (TensorMap::new("random"), SplitMix64::new(5));
        Encoder::init_tensors(&mut t, cfg.style, &cfg.channels, &mut rng, false);
        let enc = Encoder::from_tensors(&mut t, &cfg).unwrap();
        let frame = |rng: &mut SplitMix64| -> Vec<f32> {
            (0..enc.input_len() / 2).map(|_| rng.range(-1.0, 1.0) as f32).collect()
        };
        let (a, b) = (frame(&mut rng), frame(&mut rng));
        let stacked = [a.clone(), b.clone()].concat();
        let encoders: [Box<dyn PairEncoder>; 3] = [
            Box::new(ReferenceEncoder::new(enc.clone())),
            Box::new(FastEncoder::new(&enc)),
            Box::new(Bf16Encoder::new(&enc, Bf16Kernel::Reference).unwrap()),
        ];
        for mut e in encoders {
            let mut one = vec![0.0; e.feature_len()];
            let mut two = vec![f32::NAN; e.feature_len()];
            e.encode(Pair::stacked(&stacked), &mut one, 2).unwrap();
            e.encode(Pair::new(&a, &b), &mut two, 2).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one), bits(&two), "{}", e.name());
            assert!(one.iter().any(|v| *v != 0.0), "{}: a feature, not zeros", e.name());
        }
        // conv1 of the split pair is conv1 of the one tensor (not read through the pair view).
        let (mut first, mut scratch) = (Vec::new(), enc.scratch());
        let mut feature = vec![0.0; enc.feature_len()];
        enc.forward_each(Pair::new(&a, &b), &mut feature, &mut scratch, 2, |l, _, out| {
            if l == 0 {
                first = out.to_vec()
            }
        })
        .unwrap();
        let mut want = vec![f32::NAN; first.len()];
        let x = crate::ChwRef::new(&stacked, 6, 64, 96);
        enc.layers[0].forward(x, &mut want, &mut crate::ConvScratch::default(), 1);
        assert_eq!(first, want, "conv1");
        let mut e = FastEncoder::new(&enc);
        let short = Pair::stacked(&stacked[1..]);
        assert!(
            e.encode(short, &mut vec![0.0; e.feature_len()], 1).is_err(),
            "an odd length is refused"
        );
    }
}
