//! Two consecutive frames as the CNN reads them, stacked on channels (frame t−1's three
//! planes, then frame t's), each where it already lies: a stream pairs its last two frames
//! without copying them into a six-channel buffer first.

use crate::chw::ChwRef;

/// Frames `prev` and `next`, `3 x H x W` each.
#[derive(Clone, Copy, Debug)]
pub struct Pair<'a> {
    prev: &'a [f32],
    next: &'a [f32],
}

impl<'a> Pair<'a> {
    /// Panics unless the frames are as long as each other (a caller's bug; the encoders check
    /// the length against the model's input).
    pub fn new(prev: &'a [f32], next: &'a [f32]) -> Self {
        assert_eq!(prev.len(), next.len(), "two frames of one size");
        Self { prev, next }
    }

    /// A `6 x H x W` buffer (both frames in one slice, as a recorded sequence holds them);
    /// an odd length is left for the encoder's length check to refuse.
    pub fn stacked(pair: &'a [f32]) -> Self {
        let (prev, next) = pair.split_at(pair.len() / 2);
        Self { prev, next }
    }

    /// Floats of both frames.
    pub fn len(&self) -> usize {
        self.prev.len() + self.next.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn prev(&self) -> &'a [f32] {
        self.prev
    }

    pub fn next(&self) -> &'a [f32] {
        self.next
    }

    /// The `6 x h x w` view conv1 reads; panics unless each frame is `3 x h x w`.
    pub fn chw(&self, h: usize, w: usize) -> ChwRef<'a> {
        assert!(
            self.prev.len() == 3 * h * w && self.next.len() == 3 * h * w,
            "two 3 x {h} x {w} frames"
        );
        ChwRef::stacked(self.prev, self.next, h, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_reads_each_frame_where_it_lies() {
        let (h, w) = (3, 5);
        let a: Vec<f32> = (0..3 * h * w).map(|i| i as f32).collect();
        let b: Vec<f32> = (0..3 * h * w).map(|i| -(i as f32) - 1.0).collect();
        let stacked = [a.clone(), b.clone()].concat();
        let (split, one) = (Pair::new(&a, &b).chw(h, w), ChwRef::new(&stacked, 6, h, w));
        assert_eq!((split.c(), split.h(), split.w()), (6, h, w));
        for ci in 0..6 {
            assert_eq!(split.plane(ci), one.plane(ci), "channel {ci}");
        }
        assert_eq!(&*split.contiguous(), &stacked[..]);
        assert!(matches!(one.contiguous(), std::borrow::Cow::Borrowed(_)));
        let back = Pair::stacked(&stacked);
        assert_eq!((back.prev(), back.next()), (&a[..], &b[..]));
    }
}
