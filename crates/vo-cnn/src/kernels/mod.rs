//! Kernels apart from the layers that use them: a GEMM over operands packed in panels
//! ([`gemm`]), with micro-kernels for AVX-512, AVX2 + FMA and a portable one, chosen once at
//! run time ([`Isa::selected`]; `VO_ISA=generic|avx2|avx512` lowers it, for tests and
//! comparisons). The portable kernel is the oracle the others are tested against (`twins.rs`:
//! property tests of every SIMD kernel against its portable twin).

pub mod aligned;
#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod bf16;
pub mod gemm;
mod generic;
pub mod im2col;
pub mod phased;
#[cfg(test)]
mod twins;
pub mod winograd;

pub use aligned::AlignedBuf;
pub use gemm::{Activation, Epilogue, MR, NR, PackedA, gemm, pack_b_rows};

/// Orders a thread's streaming stores (the Winograd input transform's, conv1's output) before
/// what follows: a barrier's release does not order them. (Miri runs only the portable
/// kernels, which make no streaming stores, and cannot run the instruction.)
pub fn fence() {
    #[cfg(all(target_arch = "x86_64", not(miri)))]
    // SAFETY: SSE is baseline on x86_64.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

/// The instruction sets the micro-kernels are written for: vo-core's, one detector for the
/// workspace.
pub use vo_core::Isa;
