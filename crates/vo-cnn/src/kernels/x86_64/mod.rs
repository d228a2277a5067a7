//! The x86_64 kernels, one folder per instruction set; each is called only where
//! [`Isa::selected`](crate::kernels::Isa) found it (or `Bf16Kernel::available`, for bf16).

pub(crate) mod amx;
pub(crate) mod avx2;
pub(crate) mod avx512;
