//! Kernels apart from the layers that use them: a GEMM over operands packed in panels
//! ([`gemm`](mod@gemm)), the Winograd transforms ([`winograd`]), conv1's phased rows
//! ([`phased`]), the bf16 GEMM ([`bf16`]), with micro-kernels for AVX-512, AVX2 + FMA (and
//! AMX tiles for bf16) and a portable one, chosen once at run time ([`Isa::selected`];
//! `VO_ISA=generic|avx2|avx512` lowers it, for tests and comparisons).
//!
//! Laid out as tract lays out its linalg: the operation modules here hold the shapes, the
//! packing and the dispatch; the kernels live by instruction set, `generic/` (portable) and
//! `x86_64/{avx2, avx512, amx}/`, each f32 folder with its one `activate`. The portable
//! kernels are the oracles the others are tested against (`twins.rs`: property tests of every
//! SIMD kernel against its portable twin; `bf16/tests.rs` for `VDPBF16PS`; `bf16/tiled` for
//! the AMX blocking, on the tile unit's portable twin `generic/tmul.rs`).

pub mod aligned;
pub mod bf16;
pub mod gemm;
mod generic;
pub mod im2col;
pub mod phased;
#[cfg(test)]
mod twins;
pub mod winograd;
#[cfg(target_arch = "x86_64")]
mod x86_64;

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
