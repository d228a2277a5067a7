//! A buffer the threads of one job write disjoint parts of.
//!
//! Two `&mut` over the same memory alive at once are undefined behaviour even when the
//! writes through them never overlap (Miri reports it as a data race: a reborrow counts as
//! an access of everything it covers). So a shared output is handed out as raw pointers and
//! as slices of exactly the part a thread owns, never as a `&mut` over the whole.

use std::marker::PhantomData;

/// `buf`, borrowed for the job, cut into parts by the caller's own rule (channels, tiles,
/// rows): each part's `unsafe` use says why no other thread touches it at the same time.
pub struct Disjoint<'a, T> {
    ptr: *mut T,
    len: usize,
    _buf: PhantomData<&'a mut [T]>,
}

// SAFETY: a Disjoint only moves T values between threads the way `&mut [T]` split across
// them would; the callers keep the parts apart (the contract of every unsafe method).
unsafe impl<T: Send> Send for Disjoint<'_, T> {}
unsafe impl<T: Send> Sync for Disjoint<'_, T> {}

impl<'a, T> Disjoint<'a, T> {
    pub fn new(buf: &'a mut [T]) -> Self {
        Self {
            ptr: buf.as_mut_ptr(),
            len: buf.len(),
            _buf: PhantomData,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// A raw pointer to `at..at + n`, checked to lie inside the buffer, for kernels that
    /// write through pointers (strided rows, scatters).
    pub fn ptr(&self, at: usize, n: usize) -> *mut T {
        assert!(
            at.checked_add(n).is_some_and(|end| end <= self.len),
            "{at} + {n} past {}",
            self.len
        );
        // SAFETY: in bounds (checked), so the offset stays inside the allocation.
        unsafe { self.ptr.add(at) }
    }

    /// `at..at + n` to write.
    ///
    /// # Safety
    /// No other thread reads or writes `at..at + n` while the slice lives.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn slice_mut(&self, at: usize, n: usize) -> &'a mut [T] {
        // SAFETY: in bounds (`ptr`); exclusive by the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.ptr(at, n), n) }
    }

    /// `at..at + n` to read.
    ///
    /// # Safety
    /// No thread writes `at..at + n` while the slice lives (e.g. written before a barrier,
    /// read after it).
    pub unsafe fn slice(&self, at: usize, n: usize) -> &'a [T] {
        // SAFETY: in bounds (`ptr`); unwritten by the caller's contract.
        unsafe { std::slice::from_raw_parts(self.ptr(at, n), n) }
    }

    /// Element `i` (a thread's own buffer among several).
    ///
    /// # Safety
    /// As [`Self::slice_mut`] for `i..i + 1`.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn item_mut(&self, i: usize) -> &'a mut T {
        // SAFETY: the caller's contract.
        unsafe { &mut self.slice_mut(i, 1)[0] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_fill_their_own_parts() {
        let mut buf = vec![0usize; 64];
        let d = Disjoint::new(&mut buf);
        crate::run(4, &|t| {
            // SAFETY: thread t owns elements 16 t .. 16 t + 16.
            let part = unsafe { d.slice_mut(16 * t, 16) };
            for (i, x) in part.iter_mut().enumerate() {
                *x = 16 * t + i;
            }
        });
        assert!(buf.iter().enumerate().all(|(i, &x)| i == x));
    }

    #[test]
    #[should_panic(expected = "past 8")]
    fn a_part_past_the_end_is_refused() {
        let mut buf = [0.0f32; 8];
        Disjoint::new(&mut buf).ptr(4, 5);
    }
}
