//! AVX-512F (and AVX512-BF16 for [`bf16`]): the GEMM micro-kernel, the Winograd transforms,
//! conv1's phased row and the bf16 GEMM, and the one activation the f32 ones share.

use crate::kernels::Activation;
use std::arch::x86_64::*;

pub(crate) mod bf16;
pub(crate) mod gemm;
pub(crate) mod phased;
pub(crate) mod winograd;

/// The activation of every AVX-512 kernel (GEMM epilogue, Winograd output, phased conv1).
#[target_feature(enable = "avx512f")]
pub(crate) fn activate(v: __m512, act: Activation) -> __m512 {
    match act {
        Activation::None => v,
        Activation::Relu => _mm512_max_ps(v, _mm512_setzero_ps()),
        Activation::LeakyRelu(a) => {
            let keep = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, _mm512_setzero_ps());
            _mm512_mask_blend_ps(keep, _mm512_mul_ps(v, _mm512_set1_ps(a)), v)
        }
    }
}
