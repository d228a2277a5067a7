//! How a weight matrix is stored: the one thing the LSTM implementations differ in. The
//! recurrence, the state and the head are the same code for all of them; only the dot products
//! over stored rows are each format's own (`dot/`).

use crate::dot;
pub(crate) use crate::dot::Vectors;

/// A stored weight format; `f32` is the trained one, the others are converted from it.
pub trait Weight: Copy + Send + Sync + std::fmt::Debug + 'static + sealed::Sealed {
    /// The name in messages and benches.
    const NAME: &'static str;

    /// `None` where `x` does not fit the format (a weight beyond f16's range).
    fn from_f32(x: f32) -> Option<Self>;

    fn to_f32(self) -> f32;

    /// `out[j * rows + r] = block[r, ..] · xs[j]` for the `k` vectors, on this thread. Every
    /// output must come from the same operations whatever `rows` and `k` are, so that a batch
    /// of frames equals the frames one at a time, bit for bit.
    #[doc(hidden)]
    fn rows_dot(block: &[Self], rows: usize, xs: &Vectors<'_>, out: &mut [f32]);
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for half::f16 {}
}

impl Weight for f32 {
    const NAME: &'static str = "f32";

    fn from_f32(x: f32) -> Option<Self> {
        Some(x)
    }

    fn to_f32(self) -> f32 {
        self
    }

    fn rows_dot(block: &[Self], rows: usize, xs: &Vectors<'_>, out: &mut [f32]) {
        dot::f32::rows_dot(block, rows, xs, out)
    }
}

impl Weight for half::f16 {
    const NAME: &'static str = "f16";

    fn from_f32(x: f32) -> Option<Self> {
        let h = half::f16::from_f32(x);
        (h.is_finite() || !x.is_finite()).then_some(h)
    }

    fn to_f32(self) -> f32 {
        half::f16::to_f32(self)
    }

    fn rows_dot(block: &[Self], rows: usize, xs: &Vectors<'_>, out: &mut [f32]) {
        dot::f16::rows_dot(block, rows, xs, out)
    }
}
