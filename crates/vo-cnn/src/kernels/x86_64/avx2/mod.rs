//! AVX2 + FMA: the GEMM micro-kernels, the Winograd transforms and conv1's phased row, and
//! the one activation they share.

use crate::kernels::Activation;
use std::arch::x86_64::*;

pub(crate) mod gemm;
pub(crate) mod phased;
pub(crate) mod winograd;

/// The activation of every AVX2 kernel (GEMM epilogue, Winograd output, phased conv1).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn activate(v: __m256, act: Activation) -> __m256 {
    match act {
        Activation::None => v,
        Activation::Relu => _mm256_max_ps(v, _mm256_setzero_ps()),
        Activation::LeakyRelu(a) => {
            let keep = _mm256_cmp_ps::<_CMP_GE_OQ>(v, _mm256_setzero_ps());
            _mm256_blendv_ps(_mm256_mul_ps(v, _mm256_set1_ps(a)), v, keep)
        }
    }
}
