//! `vo-model`: create and inspect DeepVO model directories (config.json + model.safetensors).

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use vo_engine::DeepVo;
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::tensors::StoreAs;

#[derive(Parser, Debug)]
#[command(version, about = "Create or inspect DeepVO model directories")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Write a freshly initialised model (He-uniform convs, PyTorch LSTM init, forget bias 1).
    Init {
        #[arg(long)]
        out: PathBuf,
        /// paper | deepvo-pytorch
        #[arg(long, default_value = "paper")]
        preset: Preset,
        #[arg(long, default_value_t = 184)]
        height: usize,
        #[arg(long, default_value_t = 608)]
        width: usize,
        #[arg(long, default_value_t = 1000)]
        hidden: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Store weights as f16 (half the size; converted back to f32 at load).
        #[arg(long)]
        f16: bool,
        /// Random BatchNorm statistics instead of PyTorch's defaults (for cross-checks).
        #[arg(long)]
        perturb_batchnorm: bool,
    },
    /// Load a model directory, validate every tensor, print its shape summary.
    Info { dir: PathBuf },
}

fn main() -> Result<()> {
    vo_io::logging::init();
    match Cli::parse().cmd {
        Cmd::Init {
            out,
            preset,
            height,
            width,
            hidden,
            seed,
            f16,
            perturb_batchnorm,
        } => {
            let cfg = ModelConfig::new(preset, height, width, hidden);
            cfg.frame_size()?;
            let t = DeepVo::init_tensors(&cfg, seed, perturb_batchnorm);
            ModelDir::write(&out, &cfg, &t, if f16 { StoreAs::F16 } else { StoreAs::F32 })?;
            let params: usize = t.names().map(|n| t.get(n).map_or(0, |x| x.data.len())).sum();
            println!(
                "wrote {} ({} tensors, {:.1} M parameters)",
                out.display(),
                t.len(),
                params as f64 / 1e6
            );
        }
        Cmd::Info { dir } => {
            let m = DeepVo::load(&dir)?;
            println!("{}", serde_json::to_string_pretty(&m.config)?);
            println!(
                "encoder input 6 x {} x {}, feature {}, LSTM {} x {}",
                m.config.height,
                m.config.width,
                m.encoder.feature_len(),
                m.config.layers,
                m.config.hidden
            );
        }
    }
    Ok(())
}
