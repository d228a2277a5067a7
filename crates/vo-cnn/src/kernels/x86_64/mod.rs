//! The x86_64 kernels, one folder per instruction set; each is called only where
//! [`Isa::selected`](crate::kernels::Isa) found it (or `Bf16Kernel::available`, for bf16).
//! There is no `amx` folder yet: no AMX kernel has been written (docs/inference.md says what
//! it needs first).

pub(crate) mod avx2;
pub(crate) mod avx512;
