//! The whole network in one process: frames → pairs → conv6 features → LSTM → 6-vectors.

use anyhow::{Context, Result};
use std::path::Path;
use vo_cnn::{Encoder, EncoderScratch};
use vo_io::frame::{FrameDecoder, FrameSize};
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::rng::SplitMix64;
use vo_io::tensors::TensorMap;
use vo_lstm::{LstmState, PoseLstm};

pub struct DeepVo {
    pub config: ModelConfig,
    pub encoder: Encoder,
    pub lstm: PoseLstm,
}

impl DeepVo {
    /// Loads and validates a model directory; every tensor must be used.
    pub fn load(dir: &Path) -> Result<Self> {
        let ModelDir {
            config, mut tensors, ..
        } = ModelDir::read(dir).with_context(|| format!("cannot read model {}", dir.display()))?;
        let m = Self::from_tensors(config, &mut tensors)?;
        tensors.finish()?;
        Ok(m)
    }

    pub fn from_tensors(config: ModelConfig, tensors: &mut TensorMap) -> Result<Self> {
        let encoder = Encoder::from_tensors(tensors, &config)?;
        let lstm = PoseLstm::from_tensors(tensors, encoder.feature_len(), config.hidden, config.layers)?;
        Ok(Self { config, encoder, lstm })
    }

    /// Freshly initialised weights for `config` (see `Encoder::init_tensors`).
    pub fn init_tensors(config: &ModelConfig, seed: u64, perturb_batchnorm: bool) -> TensorMap {
        let mut rng = SplitMix64::new(seed);
        let mut t = TensorMap::new(format!("init(seed {seed})"));
        let channels = vo_cnn::channels_of(config);
        Encoder::init_tensors(&mut t, config.preset, &channels, &mut rng, perturb_batchnorm);
        let feat = vo_cnn::feature_len_with(config.height, config.width, &channels);
        PoseLstm::init_tensors(&mut t, feat, config.hidden, config.layers, &mut rng);
        t
    }

    pub fn frame_size(&self) -> Result<FrameSize> {
        Ok(self.config.frame_size()?)
    }

    pub fn decoder(&self) -> Result<FrameDecoder> {
        Ok(FrameDecoder::new(self.frame_size()?, self.config.normalization()?))
    }
}

/// Stateful streaming over frames: push one decoded frame at a time, get a 6-vector from the
/// second frame on. Owns all buffers, so the per-frame path allocates nothing in the encoder.
pub struct Stream<'m> {
    model: &'m DeepVo,
    threads: usize,
    prev: Option<Vec<f32>>,
    pair: Vec<f32>,
    feature: Vec<f32>,
    scratch: EncoderScratch,
    pub state: LstmState,
}

impl<'m> Stream<'m> {
    pub fn new(model: &'m DeepVo, threads: usize) -> Self {
        Self {
            model,
            threads,
            prev: None,
            pair: vec![0.0; model.encoder.input_len()],
            feature: vec![0.0; model.encoder.feature_len()],
            scratch: model.encoder.scratch(),
            state: model.lstm.zero_state(),
        }
    }

    /// `frame`: one normalised CHW frame. Returns the motion from the previous frame.
    pub fn push(&mut self, frame: &[f32]) -> Result<Option<[f32; 6]>> {
        let Some(prev) = self.prev.as_mut() else {
            self.prev = Some(frame.to_vec());
            return Ok(None);
        };
        vo_io::frame::stack_pair(prev, frame, &mut self.pair)?;
        prev.copy_from_slice(frame);
        self.step_pair()
    }

    /// Runs one stacked pair already in [`Stream::pair_mut`].
    pub fn step_pair(&mut self) -> Result<Option<[f32; 6]>> {
        self.model
            .encoder
            .forward(&self.pair, &mut self.feature, &mut self.scratch, self.threads)?;
        Ok(Some(self.model.lstm.step(
            &self.feature,
            &mut self.state,
            self.threads,
        )?))
    }

    pub fn pair_mut(&mut self) -> &mut [f32] {
        &mut self.pair
    }

    pub fn feature(&self) -> &[f32] {
        &self.feature
    }
}

/// A configuration for tools and tests.
pub fn config(preset: Preset, height: usize, width: usize, hidden: usize) -> ModelConfig {
    ModelConfig {
        preset,
        height,
        width,
        hidden,
        layers: 2,
        mean: [0.5; 3],
        std: [0.25; 3],
        bn_eps: 1e-5,
        leaky_slope: 0.1,
        channels: None,
        notes: Default::default(),
    }
}
