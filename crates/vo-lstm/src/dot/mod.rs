//! Dot products of stored weight rows with f32 vectors, one module per weight format, each
//! with the shared AVX2 kernel where the CPU runs it and a portable fallback.

#[cfg(target_arch = "x86_64")]
mod avx2;
pub mod f16;
pub mod f32;
