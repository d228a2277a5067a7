//! Views of a `C x H x W` tensor (row-major planes, PyTorch's layout): what a layer reads and
//! writes, its shape carried with its data instead of `(slice, h, w)` beside it.

/// A `C x H x W` tensor to read: one slice, or two slices of whole channels one after the
/// other (conv1's pair, each frame where it lies, [`crate::Pair`]).
#[derive(Clone, Copy, Debug)]
pub struct ChwRef<'a> {
    /// Channels `0..split`.
    first: &'a [f32],
    /// Channels `split..c`; empty for a single slice.
    rest: &'a [f32],
    split: usize,
    c: usize,
    h: usize,
    w: usize,
}

impl<'a> ChwRef<'a> {
    /// Panics if `data` is not `c · h · w` long.
    pub fn new(data: &'a [f32], c: usize, h: usize, w: usize) -> Self {
        assert_eq!(data.len(), c * h * w, "a {c} x {h} x {w} tensor");
        Self {
            first: data,
            rest: &[],
            split: c,
            c,
            h,
            w,
        }
    }

    /// `first`'s channels, then `rest`'s; panics unless each holds whole `h x w` planes.
    pub fn stacked(first: &'a [f32], rest: &'a [f32], h: usize, w: usize) -> Self {
        let hw = h * w;
        assert!(
            hw > 0 && first.len().is_multiple_of(hw) && rest.len().is_multiple_of(hw),
            "whole {h} x {w} planes"
        );
        Self {
            first,
            rest,
            split: first.len() / hw,
            c: (first.len() + rest.len()) / hw,
            h,
            w,
        }
    }

    /// The tensor as one slice: borrowed where it is one, else copied (layers that gather
    /// across channels; conv1, the one pair view, is never one of them).
    pub fn contiguous(&self) -> std::borrow::Cow<'a, [f32]> {
        if self.rest.is_empty() {
            std::borrow::Cow::Borrowed(self.first)
        } else {
            std::borrow::Cow::Owned([self.first, self.rest].concat())
        }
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
        let hw = self.h * self.w;
        let (part, i) = if ci < self.split {
            (self.first, ci)
        } else {
            (self.rest, ci - self.split)
        };
        &part[i * hw..(i + 1) * hw]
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
