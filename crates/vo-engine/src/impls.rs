//! The built-in implementations of the CNN and the LSTM, chosen by name (`--cnn-impl`,
//! `--lstm-impl`, `vo-daemon swap`). Each is a type built once from the loaded weights; the
//! layers never see a flag.

use crate::{Error, Result};
use vo_cnn::kernels::bf16::Bf16Kernel;
use vo_cnn::{Bf16Encoder, Encoder, FastEncoder, PairEncoder, ReferenceEncoder};
use vo_lstm::{PoseLstm, PoseRegressor, f16};

/// Names and their one parser, shared by every command line that takes them.
macro_rules! named {
    ($ty:ident, $what:literal, { $($var:ident => $name:literal, $doc:literal;)* }) => {
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $ty {
            $(#[doc = $doc] $var,)*
        }

        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$var),*];

            pub fn name(self) -> &'static str {
                match self { $($ty::$var => $name,)* }
            }

            /// `name: description` lines for `--help`.
            pub fn help() -> String {
                [$(concat!($name, ": ", $doc)),*].join("; ")
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $ty {
            type Err = Error;
            fn from_str(s: &str) -> Result<Self> {
                Self::ALL.iter().copied().find(|i| i.name() == s).ok_or_else(|| Error::UnknownImpl {
                    what: $what,
                    name: s.to_owned(),
                    known: Self::ALL.iter().map(|i| i.name()).collect::<Vec<_>>().join(", "),
                })
            }
        }
    };
}

named!(CnnImpl, "CNN", {
    Reference => "reference", "tiled im2col + faer GEMM per layer (the oracle of the others)";
    Fast => "fast", "Winograd F(4x4,3x3) for 3x3 stride 1 and (space-to-depth) 5x5 stride 2, packed GEMMs elsewhere, AVX-512/AVX2 kernels";
    Bf16 => "bf16", "weights and each layer's input rounded to bf16 (nearest even), f32 sums, bias and activation in f32: im2col + VDPBF16PS GEMMs; needs AVX512-BF16, refused without";
    Bf16Amx => "bf16-amx", "bf16 as above, summed on AMX tiles (TDPBF16PS, 32 x 32 blocks; another sum order); needs AMX-BF16, refused without; written on a CPU without AMX, so not yet what bf16 picks";
});

named!(LstmImpl, "LSTM", {
    F32 => "f32", "f32 weights as trained, AVX2/FMA matrix-vector kernel";
    F16 => "f16", "weights stored as f16 and widened in registers (F16C), f32 sums and state: half the bytes per step";
});

// Written out: the default is a decision (the fastest implementation that meets the
// accuracy bar), not the first name in the list.
#[allow(clippy::derivable_impls)]
impl Default for CnnImpl {
    /// `fast`: its conv6 features are within 1e-5 of onnxruntime's (max|Δ|/max|ort|; the
    /// accuracy bar is 1e-4), `tests/tests/onnx_crosscheck.rs`.
    fn default() -> Self {
        CnnImpl::Fast
    }
}

#[allow(clippy::derivable_impls)]
impl Default for LstmImpl {
    fn default() -> Self {
        LstmImpl::F32
    }
}

impl CnnImpl {
    /// The pair encoder of this implementation, built from the loaded weights; `bf16` is
    /// refused, naming the missing feature, where the CPU cannot run it.
    pub fn build(self, encoder: Encoder) -> Result<Box<dyn PairEncoder>> {
        Ok(match self {
            CnnImpl::Reference => Box::new(ReferenceEncoder::new(encoder)),
            CnnImpl::Fast => Box::new(FastEncoder::new(&encoder)),
            CnnImpl::Bf16 => Box::new(Bf16Encoder::new(&encoder, Bf16Kernel::Avx512Bf16)?),
            CnnImpl::Bf16Amx => Box::new(Bf16Encoder::new(&encoder, Bf16Kernel::Amx)?),
        })
    }

    /// Whether this CPU runs it.
    pub fn available(self) -> bool {
        self.missing().is_none()
    }

    /// The feature this CPU lacks for it, if any (`bf16` needs AVX512-BF16, `bf16-amx` the
    /// AMX tiles).
    pub fn missing(self) -> Option<&'static str> {
        match self {
            CnnImpl::Bf16 => Bf16Kernel::Avx512Bf16.missing(),
            CnnImpl::Bf16Amx => Bf16Kernel::Amx.missing(),
            CnnImpl::Reference | CnnImpl::Fast => None,
        }
    }

    /// Whether it rounds to bf16 (the accuracy bars of tests are wider for it).
    pub fn is_bf16(self) -> bool {
        matches!(self, CnnImpl::Bf16 | CnnImpl::Bf16Amx)
    }
}

impl LstmImpl {
    /// The LSTM of this implementation, built from the loaded f32 weights; `f16` refuses a
    /// weight beyond its range by tensor name.
    pub fn build(self, lstm: PoseLstm) -> Result<Box<dyn PoseRegressor>> {
        Ok(match self {
            LstmImpl::F32 => Box::new(lstm),
            LstmImpl::F16 => Box::new(lstm.to_weights::<f16>()?),
        })
    }
}
