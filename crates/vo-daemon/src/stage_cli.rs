//! The command line of one pipeline stage process, as one typed struct: the supervisor builds
//! it and turns it into arguments ([`StageCli::to_args`], paths kept as `OsString`), the stage
//! parses the same struct. `vo-stage` and `vo-daemon stage` (the daemon's own executable, when
//! `vo-stage` was not built beside it) both take it. See [`crate::contract`] for what an
//! implementation must read and write.

use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;
use vo_engine::{CnnImpl, LstmImpl};

/// Defaults shared by `vo-daemon run` and the stage command lines, each defined once.
pub mod defaults {
    /// Compute threads of the CNN and LSTM stages.
    pub const THREADS: usize = 2;
    /// A file written in place is complete once its size has been stable this long.
    pub const SETTLE_MS: u64 = 100;
    /// How long a file that could not be read holds back the files after it, waiting for it to
    /// change (a writer that paused mid-file), before it is reported as bad.
    pub const RETRY_MS: u64 = 1000;
    /// Most frames the LSTM stage computes together (see `contract::MAX_BATCH`).
    pub const MAX_BATCH: u32 = crate::contract::MAX_BATCH as u32;
}

#[derive(Parser, Debug, Clone, PartialEq)]
#[command(version, about = "One DeepVO pipeline stage (decode, cnn or lstm) over iceoryx2")]
pub struct StageCli {
    /// Daemon run id: services live under deepvo/<id>/.
    #[arg(long)]
    pub id: String,
    /// iceoryx2's folder for this daemon (inside its private runtime directory).
    #[arg(long)]
    pub ipc_root: PathBuf,
    #[command(subcommand)]
    pub stage: StageArgs,
}

#[derive(Subcommand, Debug, Clone, PartialEq)]
pub enum StageArgs {
    /// Watch camera directories, decode complete images into shared memory.
    Decode(DecodeArgs),
    /// Pair frames and run the encoder.
    Cnn(CnnArgs),
    /// Run the stateful LSTM and integrate poses.
    Lstm(LstmArgs),
}

#[derive(Args, Debug, Clone, PartialEq)]
pub struct DecodeArgs {
    /// A camera directory; one per camera, the i-th with the i-th --state-dir.
    #[arg(long = "camera-dir", required = true)]
    pub camera_dirs: Vec<PathBuf>,
    /// The camera's stream state (`resume.json` there says where to continue; decoded files
    /// are copied to `frames/` there, so a restart never needs a file the camera deleted).
    #[arg(long = "state-dir", required = true)]
    pub state_dirs: Vec<PathBuf>,
    #[arg(long)]
    pub model: PathBuf,
    /// Stream id written into every header.
    #[arg(long, default_value_t = 0)]
    pub sequence: u64,
    /// A file is complete once its size has not changed for this long (ms).
    #[arg(long, default_value_t = defaults::SETTLE_MS)]
    pub settle_ms: u64,
    /// A file that could not be read is read again if it changes within this long (ms).
    #[arg(long, default_value_t = defaults::RETRY_MS)]
    pub retry_ms: u64,
    /// End the stream once no file was complete or being written for this long (ms).
    #[arg(long)]
    pub exit_after_idle_ms: Option<u64>,
    /// End the stream at the next frame boundary once this file exists.
    #[arg(long)]
    pub stop_file: Option<PathBuf>,
}

#[derive(Args, Debug, Clone, PartialEq)]
pub struct CnnArgs {
    #[arg(long)]
    pub model: PathBuf,
    #[arg(long, default_value_t = defaults::THREADS)]
    pub threads: usize,
    /// Built-in implementation (an external stage may ignore it).
    #[arg(long = "impl")]
    pub implementation: Option<CnnImpl>,
}

#[derive(Args, Debug, Clone, PartialEq)]
pub struct LstmArgs {
    #[arg(long)]
    pub model: PathBuf,
    #[arg(long, default_value_t = defaults::THREADS)]
    pub threads: usize,
    /// Built-in implementation (an external stage may ignore it).
    #[arg(long = "impl")]
    pub implementation: Option<LstmImpl>,
    /// Per camera: the state is saved after every frame under `lstm/` here, and `resume.json`
    /// says which saved state to continue from.
    #[arg(long = "state-dir", required = true)]
    pub state_dirs: Vec<PathBuf>,
    /// Most frames computed together while decode reports files waiting behind them.
    #[arg(long, default_value_t = defaults::MAX_BATCH, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub max_batch: u32,
}

/// `--flag value` pairs, values kept as they are (`OsString`).
struct ArgList(Vec<OsString>);

impl ArgList {
    fn flag(&mut self, name: &str, value: impl Into<OsString>) -> &mut Self {
        self.0.push(format!("--{name}").into());
        self.0.push(value.into());
        self
    }

    fn some<T: ToString>(&mut self, name: &str, value: &Option<T>) -> &mut Self {
        if let Some(v) = value {
            self.flag(name, v.to_string());
        }
        self
    }

    fn paths(&mut self, name: &str, values: &[PathBuf]) -> &mut Self {
        for v in values {
            self.flag(name, v.clone());
        }
        self
    }
}

impl StageCli {
    /// The arguments that parse back to `self` (program name not included).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = ArgList(Vec::new());
        a.flag("id", self.id.clone()).flag("ipc-root", self.ipc_root.clone());
        match &self.stage {
            StageArgs::Decode(d) => {
                a.0.push("decode".into());
                a.paths("camera-dir", &d.camera_dirs)
                    .paths("state-dir", &d.state_dirs)
                    .flag("model", d.model.clone())
                    .flag("sequence", d.sequence.to_string())
                    .flag("settle-ms", d.settle_ms.to_string())
                    .flag("retry-ms", d.retry_ms.to_string())
                    .some("exit-after-idle-ms", &d.exit_after_idle_ms);
                if let Some(s) = &d.stop_file {
                    a.flag("stop-file", s.clone());
                }
            }
            StageArgs::Cnn(c) => {
                a.0.push("cnn".into());
                a.flag("model", c.model.clone())
                    .flag("threads", c.threads.to_string())
                    .some("impl", &c.implementation);
            }
            StageArgs::Lstm(l) => {
                a.0.push("lstm".into());
                a.flag("model", l.model.clone())
                    .flag("threads", l.threads.to_string())
                    .some("impl", &l.implementation)
                    .paths("state-dir", &l.state_dirs)
                    .flag("max-batch", l.max_batch.to_string());
            }
        }
        a.0
    }

    pub fn stage(&self) -> crate::contract::Stage {
        match self.stage {
            StageArgs::Decode(_) => crate::contract::Stage::Decode,
            StageArgs::Cnn(_) => crate::contract::Stage::Cnn,
            StageArgs::Lstm(_) => crate::contract::Stage::Lstm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::ffi::OsStringExt;

    fn round_trip(cli: StageCli) {
        let mut args: Vec<OsString> = vec!["vo-stage".into()];
        args.extend(cli.to_args());
        assert_eq!(StageCli::try_parse_from(args).unwrap(), cli);
    }

    #[test]
    fn every_stage_line_parses_back_to_itself_non_utf8_paths_included() {
        let odd = PathBuf::from(OsString::from_vec(b"/tmp/cam\xff\xfe".to_vec()));
        let common = |stage| StageCli {
            id: "7-0".into(),
            ipc_root: PathBuf::from("/run/user/0/deepvo/iceoryx2"),
            stage,
        };
        round_trip(common(StageArgs::Decode(DecodeArgs {
            camera_dirs: vec![odd.clone(), "/b".into()],
            state_dirs: vec!["/s1".into(), odd.join("s")],
            model: odd.join("m"),
            sequence: 42,
            settle_ms: 7,
            retry_ms: 9,
            exit_after_idle_ms: Some(1500),
            stop_file: Some(odd.join("stop")),
        })));
        round_trip(common(StageArgs::Cnn(CnnArgs {
            model: "/m".into(),
            threads: 1,
            implementation: Some(CnnImpl::Reference),
        })));
        round_trip(common(StageArgs::Lstm(LstmArgs {
            model: "/m".into(),
            threads: 3,
            implementation: None,
            state_dirs: vec![odd],
            max_batch: 2,
        })));
    }
}
