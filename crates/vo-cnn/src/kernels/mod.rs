//! Kernels apart from the layers that use them: a GEMM over operands packed in panels
//! ([`gemm`]), with micro-kernels for AVX-512, AVX2 + FMA and a portable one, chosen once at
//! run time ([`Isa::detected`]; `VO_CNN_ISA=generic|avx2|avx512` forces one, for tests and
//! comparisons). The portable kernel is the oracle the others are tested against.

pub mod aligned;
#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod gemm;
mod generic;
pub mod im2col;
pub mod phased;
pub mod winograd;

pub use aligned::AlignedBuf;
pub use gemm::{Activation, Epilogue, MR, NR, PackedA, gemm, pack_b_rows};

/// Orders a thread's streaming stores (the Winograd input transform's, conv1's output) before
/// what follows: a barrier's release does not order them.
pub fn fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is baseline on x86_64.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

/// Instruction sets the micro-kernels are written for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Generic,
    Avx2Fma,
    Avx512,
}

impl Isa {
    /// The best this CPU runs (or `VO_CNN_ISA`, if it names one the CPU has).
    pub fn detected() -> Isa {
        static ISA: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *ISA.get_or_init(|| {
            let best = Self::best();
            match std::env::var("VO_CNN_ISA").as_deref() {
                Ok("generic") => Isa::Generic,
                Ok("avx2") if best != Isa::Generic => Isa::Avx2Fma,
                _ => best,
            }
        })
    }

    fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Isa::Avx2Fma;
            }
        }
        Isa::Generic
    }

    /// Whether this CPU can run `self`'s kernels.
    pub fn available(self) -> bool {
        match self {
            Isa::Generic => true,
            Isa::Avx2Fma => matches!(Self::best(), Isa::Avx2Fma | Isa::Avx512),
            Isa::Avx512 => Self::best() == Isa::Avx512,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Generic => "generic",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Avx512 => "avx512",
        }
    }
}
