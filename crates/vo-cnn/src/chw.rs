//! Views of a `C x H x W` tensor (row-major planes, PyTorch's layout): what a layer reads and
//! writes, its shape carried with its data instead of `(slice, h, w)` beside it.

/// A `C x H x W` tensor to read.
#[derive(Clone, Copy, Debug)]
pub struct ChwRef<'a> {
    data: &'a [f32],
    c: usize,
    h: usize,
    w: usize,
}

impl<'a> ChwRef<'a> {
    /// Panics if `data` is not `c · h · w` long.
    pub fn new(data: &'a [f32], c: usize, h: usize, w: usize) -> Self {
        assert_eq!(data.len(), c * h * w, "a {c} x {h} x {w} tensor");
        Self { data, c, h, w }
    }

    pub fn data(&self) -> &'a [f32] {
        self.data
    }

    pub fn c(&self) -> usize {
        self.c
    }

    pub fn h(&self) -> usize {
        self.h
    }

    pub fn w(&self) -> usize {
        self.w
    }

    /// Channel `ci`'s `h x w` plane.
    pub fn plane(&self, ci: usize) -> &'a [f32] {
        &self.data[ci * self.h * self.w..(ci + 1) * self.h * self.w]
    }
}

/// A `C x H x W` tensor to write.
#[derive(Debug)]
pub struct ChwMut<'a> {
    data: &'a mut [f32],
    c: usize,
    h: usize,
    w: usize,
}

impl<'a> ChwMut<'a> {
    /// Panics if `data` is not `c · h · w` long.
    pub fn new(data: &'a mut [f32], c: usize, h: usize, w: usize) -> Self {
        assert_eq!(data.len(), c * h * w, "a {c} x {h} x {w} tensor");
        Self { data, c, h, w }
    }

    /// The shape, as (C, H, W).
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.c, self.h, self.w)
    }

    pub fn into_data(self) -> &'a mut [f32] {
        self.data
    }
}
