//! What the fast encoder asks of a layer implementation: its output shape, and a forward pass
//! from a view into a view on the micro-kernels of an ISA, with the scratch it owns.

use crate::chw::{ChwMut, ChwRef};
use crate::kernels::Isa;

pub trait ConvLayer {
    /// Buffers kept between calls (and shared by the layers of an encoder that use this
    /// implementation).
    type Scratch: Default;

    fn cout(&self) -> usize;

    /// Output (H, W) for an `h x w` input.
    fn out_hw(&self, h: usize, w: usize) -> (usize, usize);

    /// `out` must be `cout x out_hw(input)` (checked).
    fn forward(&self, isa: Isa, input: ChwRef<'_>, out: ChwMut<'_>, scratch: &mut Self::Scratch, threads: usize);

    /// [`Self::forward`] into a new tensor (tests and benchmarks).
    fn forward_new(&self, isa: Isa, input: ChwRef<'_>, scratch: &mut Self::Scratch, threads: usize) -> Vec<f32> {
        let (oh, ow) = self.out_hw(input.h(), input.w());
        let mut out = vec![f32::NAN; self.cout() * oh * ow];
        self.forward(isa, input, ChwMut::new(&mut out, self.cout(), oh, ow), scratch, threads);
        out
    }
}

/// The input's (H, W) and the output's data, for a layer of `cin` input channels; panics
/// unless `out` is what `layer` makes of `input` (a caller's bug, not bad data).
pub(crate) fn unpack<'b, L: ConvLayer + ?Sized>(
    layer: &L,
    cin: usize,
    input: ChwRef<'_>,
    out: ChwMut<'b>,
) -> ((usize, usize), &'b mut [f32]) {
    assert_eq!(input.c(), cin, "input channels");
    let (h, w) = (input.h(), input.w());
    let (oh, ow) = layer.out_hw(h, w);
    assert_eq!(out.shape(), (layer.cout(), oh, ow), "output shape");
    ((h, w), out.into_data())
}
