//! A model directory as the network: the whole of it, or only the part one stage runs.

use crate::{Error, Result};
use std::path::Path;
use vo_cnn::{ConvStyle, Encoder, EncoderConfig};
use vo_io::frame::{FrameDecoder, FrameSize};
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::rng::SplitMix64;
use vo_io::tensors::TensorMap;
use vo_lstm::PoseLstm;

/// The weights of the network: the reference encoder and the LSTM.
pub struct DeepVo {
    pub config: ModelConfig,
    pub encoder: Encoder,
    pub lstm: PoseLstm,
}

/// Tensors of the convolutional encoder (`convN.*`).
pub fn is_encoder_tensor(name: &str) -> bool {
    name.starts_with("conv")
}

/// Tensors of the recurrent part and its head (`rnn.*`, `linear.*`).
pub fn is_lstm_tensor(name: &str) -> bool {
    name.starts_with("rnn.") || name.starts_with("linear.")
}

/// The encoder's part of a model config.
pub fn encoder_config(config: &ModelConfig) -> EncoderConfig {
    EncoderConfig {
        style: match config.preset {
            Preset::Paper => ConvStyle::Biased,
            Preset::DeepVoPytorch => ConvStyle::BatchNorm,
        },
        height: config.height,
        width: config.width,
        channels: channels(config),
        bn_eps: config.bn_eps,
        leaky_slope: config.leaky_slope,
    }
}

/// The channels a model config asks for: its own, or Table I's.
pub fn channels(config: &ModelConfig) -> [usize; 9] {
    config.channels.unwrap_or(vo_cnn::TABLE_I_CHANNELS)
}

fn in_dir<T>(dir: &Path, r: Result<T>) -> Result<T> {
    r.map_err(|e| Error::Model {
        dir: dir.to_owned(),
        cause: Box::new(e),
    })
}

/// The encoder alone (what the CNN stage holds): `conv*` tensors only, each used.
pub fn load_encoder(dir: &Path) -> Result<(ModelConfig, Encoder)> {
    in_dir(
        dir,
        (|| {
            let mut md = ModelDir::read_part(dir, is_encoder_tensor)?;
            let enc = Encoder::from_tensors(&mut md.tensors, &encoder_config(&md.config))?;
            md.tensors.finish()?;
            Ok((md.config, enc))
        })(),
    )
}

/// The LSTM and head alone (what the LSTM stage holds): `rnn.*` and `linear.*`, each used.
pub fn load_lstm(dir: &Path) -> Result<(ModelConfig, PoseLstm)> {
    in_dir(
        dir,
        (|| {
            let mut md = ModelDir::read_part(dir, is_lstm_tensor)?;
            let lstm = lstm_from(&md.config, &mut md.tensors)?;
            md.tensors.finish()?;
            Ok((md.config, lstm))
        })(),
    )
}

fn lstm_from(config: &ModelConfig, tensors: &mut TensorMap) -> Result<PoseLstm> {
    let feature = vo_cnn::feature_len_with(config.height, config.width, &channels(config));
    Ok(PoseLstm::from_tensors(tensors, feature, config.hidden, config.layers)?)
}

/// Checks a model directory without loading its weights: the config, and that every tensor
/// belongs to the encoder or the LSTM (their shapes are checked by whichever loads them).
pub fn check_names(dir: &Path) -> Result<ModelConfig> {
    in_dir(
        dir,
        (|| {
            let config = ModelDir::read_config(dir)?;
            let path = ModelDir::weights_path(dir);
            let names = vo_io::tensors::safetensors_names(&path)?;
            if let Some(n) = names.iter().find(|n| !is_encoder_tensor(n) && !is_lstm_tensor(n)) {
                let e = vo_io::tensors::TensorError::new(&path, n, vo_io::tensors::UNEXPECTED);
                return Err(vo_io::Error::Tensor(e).into());
            }
            Ok(config)
        })(),
    )
}

impl DeepVo {
    /// Loads and validates a model directory; every tensor must be used.
    pub fn load(dir: &Path) -> Result<Self> {
        in_dir(
            dir,
            (|| {
                let ModelDir {
                    config, mut tensors, ..
                } = ModelDir::read(dir)?;
                let m = Self::from_tensors(config, &mut tensors)?;
                tensors.finish()?;
                Ok(m)
            })(),
        )
    }

    pub fn from_tensors(config: ModelConfig, tensors: &mut TensorMap) -> Result<Self> {
        let encoder = Encoder::from_tensors(tensors, &encoder_config(&config))?;
        let lstm = lstm_from(&config, tensors)?;
        Ok(Self { config, encoder, lstm })
    }

    /// Freshly initialised weights for `config` (see `Encoder::init_tensors`).
    pub fn init_tensors(config: &ModelConfig, seed: u64, perturb_batchnorm: bool) -> TensorMap {
        let mut rng = SplitMix64::new(seed);
        let mut t = TensorMap::new(format!("init(seed {seed})"));
        let enc = encoder_config(config);
        Encoder::init_tensors(&mut t, enc.style, &enc.channels, &mut rng, perturb_batchnorm);
        let channels = enc.channels;
        let feat = vo_cnn::feature_len_with(config.height, config.width, &channels);
        PoseLstm::init_tensors(&mut t, feat, config.hidden, config.layers, &mut rng);
        t
    }

    pub fn frame_size(&self) -> Result<FrameSize> {
        Ok(self.config.frame_size()?)
    }

    pub fn decoder(&self) -> Result<FrameDecoder> {
        decoder(&self.config)
    }
}

/// The frame decoder a model's config asks for.
pub fn decoder(config: &ModelConfig) -> Result<FrameDecoder> {
    Ok(FrameDecoder::new(config.frame_size()?, config.normalization()?))
}
