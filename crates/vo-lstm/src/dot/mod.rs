//! Dot products of stored weight rows with f32 vectors, one module per weight format, each
//! with the shared SIMD kernels where the CPU runs them and a portable fallback.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod f16;
pub mod f32;

/// The vectors of one product as the kernels read them, laid out once per product (not once
/// per block of rows).
pub struct Vectors<'a> {
    /// `k x cols`, row-major.
    pub plain: &'a [f32],
    pub k: usize,
    pub cols: usize,
    /// Pairs interleaved for the AVX-512 kernel ([`avx512::pair`]); empty where that kernel
    /// does not run (no AVX-512, or a single vector, which gains nothing from it).
    paired: Vec<Line>,
}

/// Sixteen floats on a cache line of their own: the AVX-512 kernel loads the pairs a line at a
/// time (from a `Vec<f32>`, which starts 16 bytes into a line, 3 loads in 4 would straddle two).
#[derive(Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Line(pub [f32; 16]);

impl<'a> Vectors<'a> {
    pub fn new(plain: &'a [f32], k: usize, cols: usize) -> Self {
        assert_eq!(plain.len(), k * cols, "vectors");
        #[cfg(target_arch = "x86_64")]
        let paired = if k >= 2 && avx512::available() {
            avx512::pair(plain, k, cols)
        } else {
            Vec::new()
        };
        #[cfg(not(target_arch = "x86_64"))]
        let paired = Vec::new();
        Self { plain, k, cols, paired }
    }

    /// Whether the AVX-512 kernel takes these vectors (its bits equal the AVX2 kernel's).
    #[cfg(target_arch = "x86_64")]
    fn paired(&self) -> bool {
        !self.paired.is_empty()
    }

    /// The paired copy as floats.
    #[cfg(target_arch = "x86_64")]
    fn paired_floats(&self) -> &[f32] {
        // SAFETY: a Line is 16 f32 and nothing else (repr C).
        unsafe { std::slice::from_raw_parts(self.paired.as_ptr().cast(), self.paired.len() * 16) }
    }
}
