//! A model directory: `config.json` + `model.safetensors` (DeepVO-pytorch state-dict names).

use crate::frame::{FrameSize, Normalization};
use crate::tensors::{StoreAs, TensorMap, read_safetensors_where, safetensors_bytes};
use crate::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Which variant of the encoder the weights are for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Preset {
    /// The paper: conv with bias, ReLU after every conv but conv6.
    #[serde(rename = "paper")]
    Paper,
    /// ChiWeiHsiao/DeepVO-pytorch: conv without bias + BatchNorm + LeakyReLU(0.1), conv6 included.
    #[serde(rename = "deepvo-pytorch")]
    DeepVoPytorch,
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Self::Paper),
            "deepvo-pytorch" => Ok(Self::DeepVoPytorch),
            o => Err(format!("unknown preset {o:?} (paper or deepvo-pytorch)")),
        }
    }
}

fn default_layers() -> usize {
    2
}

fn default_bn_eps() -> f32 {
    1e-5
}

fn default_slope() -> f32 {
    0.1
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    pub preset: Preset,
    pub height: usize,
    pub width: usize,
    /// LSTM hidden size (paper: 1000).
    pub hidden: usize,
    /// Stacked LSTM layers (paper: 2).
    #[serde(default = "default_layers")]
    pub layers: usize,
    /// Normalisation `x = (p/255 - mean_c) / std_c`, RGB.
    pub mean: [f32; 3],
    pub std: [f32; 3],
    #[serde(default = "default_bn_eps")]
    pub bn_eps: f32,
    #[serde(default = "default_slope")]
    pub leaky_slope: f32,
    /// Output channels of conv1 … conv6 when narrower than Table I (64 … 1024), for models
    /// small enough to bundle and fast to train; absent means Table I.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<[usize; 9]>,
    /// Free-form provenance (training command, data, commit).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub notes: BTreeMap<String, String>,
}

impl ModelConfig {
    /// A config with the defaults every model directory gets for fields it leaves out
    /// (2 layers, BatchNorm ε 1e-5, LeakyReLU slope 0.1, Table I channels) and a placeholder
    /// normalisation (`mean` 0.5, `std` 0.25) that training replaces with the data's.
    pub fn new(preset: Preset, height: usize, width: usize, hidden: usize) -> Self {
        Self {
            preset,
            height,
            width,
            hidden,
            layers: default_layers(),
            mean: [0.5; 3],
            std: [0.25; 3],
            bn_eps: default_bn_eps(),
            leaky_slope: default_slope(),
            channels: None,
            notes: BTreeMap::new(),
        }
    }

    /// The input size; any size from 64 up loads, so that DeepVO-pytorch's 608 x 184 works.
    pub fn frame_size(&self) -> Result<FrameSize> {
        FrameSize::any(self.width, self.height)
    }

    pub fn normalization(&self) -> Result<Normalization> {
        Normalization::new(self.mean, self.std)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        self.frame_size().map_err(|e| Error::dataset(path, e.to_string()))?;
        self.normalization().map_err(|e| Error::dataset(path, e.to_string()))?;
        if self.hidden == 0 || self.layers == 0 {
            return Err(Error::dataset(path, "hidden and layers must be positive"));
        }
        if self.channels.is_some_and(|c| c.contains(&0)) {
            return Err(Error::dataset(path, "channels must be positive"));
        }
        Ok(())
    }
}

/// A loaded model directory: its configuration and all its tensors, converted to f32.
pub struct ModelDir {
    pub dir: PathBuf,
    pub config: ModelConfig,
    pub tensors: TensorMap,
}

impl ModelDir {
    pub fn read(dir: &Path) -> Result<Self> {
        Self::read_part(dir, |_| true)
    }

    /// The config and only the tensors `keep` accepts (each pipeline stage loads its part).
    pub fn read_part(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Self> {
        let config = Self::read_config(dir)?;
        let tensors = read_safetensors_where(&Self::weights_path(dir), keep)?;
        Ok(Self {
            dir: dir.to_owned(),
            config,
            tensors,
        })
    }

    /// `config.json` alone, validated.
    pub fn read_config(dir: &Path) -> Result<ModelConfig> {
        if !dir.is_dir() {
            return Err(Error::dataset(dir, "model directory does not exist"));
        }
        let cfg_path = dir.join("config.json");
        let text = crate::poses::read_text(&cfg_path)?;
        let config: ModelConfig = serde_json::from_str(&text)
            .map_err(|e| Error::parse(&cfg_path, e.line(), format!("invalid model config: {e}")))?;
        config.validate(&cfg_path)?;
        Ok(config)
    }

    pub fn weights_path(dir: &Path) -> PathBuf {
        dir.join("model.safetensors")
    }

    /// Writes `config.json` and `model.safetensors` (creating `dir`).
    pub fn write(dir: &Path, config: &ModelConfig, tensors: &TensorMap, store: StoreAs) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let cfg = dir.join("config.json");
        let json = serde_json::to_string_pretty(config).expect("config serialises") + "\n";
        std::fs::write(&cfg, json).map_err(|e| Error::io(&cfg, e))?;
        let st = dir.join("model.safetensors");
        let meta = BTreeMap::from([("format".to_string(), "pt".to_string())]);
        std::fs::write(&st, safetensors_bytes(tensors, store, &meta)).map_err(|e| Error::io(&st, e))
    }
}
