//! The portable kernels: plain loops the compiler vectorises for whatever it targets. Each is
//! the oracle its SIMD twins are property-tested against (`kernels/twins.rs`,
//! `kernels/bf16/tests.rs`), and what runs on a CPU with none of them (`VO_ISA=generic`).

pub(crate) mod bf16;
pub(crate) mod gemm;
pub(crate) mod phased;
pub(crate) mod tmul;
pub(crate) mod winograd;
