//! A model directory's config for weights trained elsewhere (a DeepVO-pytorch state dict):
//! what the tensors say (preset, hidden size, layers, channels) and what they cannot (the frame
//! size and the normalisation the network was trained with), checked by loading the result.

use crate::{DeepVo, Error, Result};
use vo_io::model::{ModelConfig, Preset};
use vo_io::tensors::TensorMap;

/// DeepVO-pytorch's normalisation (its `params.py`): `(p/255 - 0.5 - img_means) / img_stds`,
/// which is ours, `(p/255 - mean) / std`, with `mean = 0.5 + img_means` and `std = img_stds`.
pub const DEEPVO_PYTORCH_MEAN: [f32; 3] = [
    (0.5 + 0.190_077_648_766_198_65) as f32,
    (0.5 + 0.151_703_881_571_312_37) as f32,
    (0.5 + 0.106_594_456_656_508_64) as f32,
];
pub const DEEPVO_PYTORCH_STD: [f32; 3] = [
    0.261_078_400_946_913_9_f64 as f32,
    0.257_293_169_289_358_14_f64 as f32,
    0.251_638_238_150_399_15_f64 as f32,
];

/// What the tensors cannot say.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub height: usize,
    pub width: usize,
    /// `None`: from the tensors (BatchNorm tensors → `deepvo-pytorch`, conv biases → `paper`).
    pub preset: Option<Preset>,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// Removes BatchNorm's `*.num_batches_tracked` counters (training bookkeeping, which the
/// safetensors reader skips too); returns how many there were.
pub fn drop_batchnorm_counters(tensors: &mut TensorMap) -> usize {
    let names: Vec<String> = tensors
        .names()
        .filter(|n| vo_io::tensors::is_batchnorm_counter(n))
        .map(str::to_owned)
        .collect();
    for n in &names {
        tensors.remove(n);
    }
    names.len()
}

/// The config for `tensors`, validated by building the network from them.
pub fn config_for(tensors: &TensorMap, opts: &ImportOptions) -> Result<ModelConfig> {
    let shape = |name: &str| tensors.get(name).map(|t| t.shape.clone());
    let preset = match opts.preset {
        Some(p) => p,
        None if shape("conv1.1.running_mean").is_some() => Preset::DeepVoPytorch,
        None if shape("conv1.0.bias").is_some() => Preset::Paper,
        None => {
            return Err(invalid(
                "neither conv1.1.running_mean (deepvo-pytorch) nor conv1.0.bias (paper): not a DeepVO state dict",
            ));
        }
    };
    let hidden = match shape("rnn.weight_hh_l0").as_deref() {
        Some([g, h]) if *g == 4 * *h => *h,
        Some(s) => return Err(invalid(&format!("rnn.weight_hh_l0 is {s:?}, not [4 hidden, hidden]"))),
        None => return Err(invalid("no rnn.weight_hh_l0: not a DeepVO state dict")),
    };
    let layers = (0..)
        .take_while(|l| shape(&format!("rnn.weight_ih_l{l}")).is_some())
        .count();
    let mut channels = [0; 9];
    for (c, spec) in channels.iter_mut().zip(vo_cnn::TABLE_I) {
        let name = format!("conv{}.0.weight", &spec.name[4..]);
        *c = match shape(&name).as_deref() {
            Some([cout, ..]) => *cout,
            _ => return Err(invalid(&format!("no {name}: not a DeepVO state dict"))),
        };
    }
    let mut cfg = ModelConfig::new(preset, opts.height, opts.width, hidden);
    cfg.layers = layers;
    cfg.mean = opts.mean;
    cfg.std = opts.std;
    cfg.channels = (channels != vo_cnn::TABLE_I_CHANNELS).then_some(channels);
    cfg.frame_size()?;
    cfg.normalization()?;
    let mut check = tensors.clone();
    DeepVo::from_tensors(cfg.clone(), &mut check)?;
    check.finish()?;
    Ok(cfg)
}

fn invalid(msg: &str) -> Error {
    Error::Import(msg.to_owned())
}
