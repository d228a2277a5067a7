//! Which implementation each stage runs: a built-in one (by name, run by `vo-stage`) or an
//! external executable that speaks the stage contract. Parsed once here for `vo-daemon run`,
//! `vo-daemon swap` and the daemon's side of a swap.

use crate::contract::Stage;
use crate::trust::trusted_executable;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use vo_engine::{CnnImpl, LstmImpl};

/// The decode stage's one built-in implementation (the `image` crate, resize, normalise).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecodeImpl;

impl DecodeImpl {
    pub const NAME: &'static str = "image";
}

impl FromStr for DecodeImpl {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == Self::NAME {
            Ok(Self)
        } else {
            Err(format!("built in: {}", Self::NAME))
        }
    }
}

impl std::fmt::Display for DecodeImpl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(Self::NAME)
    }
}

/// Whether a built-in implementation runs on this CPU: checked when it is chosen, so that an
/// impossible choice is refused at once rather than failing its stage at every restart.
pub trait RunsHere {
    fn runs_here(&self) -> Result<(), String> {
        Ok(())
    }
}

impl RunsHere for DecodeImpl {}
impl RunsHere for LstmImpl {}

impl RunsHere for CnnImpl {
    fn runs_here(&self) -> Result<(), String> {
        match self.missing() {
            None => Ok(()),
            Some(feature) => Err(format!(
                "{self} needs {feature}, which this CPU does not have (or VO_ISA rules out)"
            )),
        }
    }
}

/// A built-in implementation or an external executable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Choice<B> {
    Builtin(B),
    External(PathBuf),
}

impl<B: FromStr + std::fmt::Display + RunsHere> Choice<B>
where
    B::Err: std::fmt::Display,
{
    /// A built-in name, or a path (it contains a `/`) to an executable that may run as a
    /// stage ([`trusted_executable`]), kept as its canonical path: the path run is the one
    /// checked, and means the same from any folder.
    pub fn parse(stage: Stage, s: &str) -> Result<Self, String> {
        match B::from_str(s) {
            Ok(b) => match b.runs_here() {
                Ok(()) => Ok(Choice::Builtin(b)),
                Err(why) => Err(format!("refusing {s:?} as the {stage} stage: {why}")),
            },
            Err(e) if !s.contains('/') => Err(format!(
                "unknown {stage} implementation {s:?} ({e}; or a path to an executable)"
            )),
            Err(_) => match trusted_executable(Path::new(s)) {
                Ok(p) => Ok(Choice::External(p)),
                Err(why) => Err(format!("refusing {s:?} as the {stage} stage: {why}")),
            },
        }
    }

    /// Checks again that an external executable may still run (before each start).
    pub fn recheck(&self) -> Result<(), String> {
        match self {
            Choice::External(p) => match trusted_executable(p) {
                Ok(now) if now == *p => Ok(()),
                Ok(now) => Err(format!("{} now leads to {}", p.display(), now.display())),
                Err(why) => Err(why),
            },
            Choice::Builtin(_) => Ok(()),
        }
    }

    pub fn builtin(&self) -> Option<&B> {
        match self {
            Choice::Builtin(b) => Some(b),
            Choice::External(_) => None,
        }
    }
}

impl<B: std::fmt::Display> std::fmt::Display for Choice<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Choice::Builtin(b) => b.fmt(f),
            Choice::External(p) => write!(f, "{}", p.display()),
        }
    }
}

/// What runs each stage.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Impls {
    pub decode: Choice<DecodeImpl>,
    pub cnn: Choice<CnnImpl>,
    pub lstm: Choice<LstmImpl>,
}

impl Default for Impls {
    fn default() -> Self {
        Self {
            decode: Choice::Builtin(DecodeImpl),
            cnn: Choice::Builtin(CnnImpl::default()),
            lstm: Choice::Builtin(LstmImpl::default()),
        }
    }
}

impl Impls {
    /// `self` with `stage` running `name` (parsed and checked).
    pub fn with(&self, stage: Stage, name: &str) -> Result<Self, String> {
        let mut next = self.clone();
        match stage {
            Stage::Decode => next.decode = Choice::parse(stage, name)?,
            Stage::Cnn => next.cnn = Choice::parse(stage, name)?,
            Stage::Lstm => next.lstm = Choice::parse(stage, name)?,
        }
        Ok(next)
    }

    pub fn name(&self, stage: Stage) -> String {
        match stage {
            Stage::Decode => self.decode.to_string(),
            Stage::Cnn => self.cnn.to_string(),
            Stage::Lstm => self.lstm.to_string(),
        }
    }

    pub fn external(&self, stage: Stage) -> Option<&Path> {
        match stage {
            Stage::Decode => match &self.decode {
                Choice::External(p) => Some(p),
                Choice::Builtin(_) => None,
            },
            Stage::Cnn => match &self.cnn {
                Choice::External(p) => Some(p),
                Choice::Builtin(_) => None,
            },
            Stage::Lstm => match &self.lstm {
                Choice::External(p) => Some(p),
                Choice::Builtin(_) => None,
            },
        }
    }

    pub fn recheck(&self) -> Result<(), String> {
        Stage::ALL.iter().try_for_each(|&s| self.recheck_stage(s))
    }

    /// Checks again that `stage`'s executable may still run (before each start).
    pub fn recheck_stage(&self, stage: Stage) -> Result<(), String> {
        match stage {
            Stage::Decode => self.decode.recheck(),
            Stage::Cnn => self.cnn.recheck(),
            Stage::Lstm => self.lstm.recheck(),
        }
    }
}
