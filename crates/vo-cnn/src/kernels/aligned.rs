//! A scratch buffer of f32 that starts on a 64-byte boundary, lies on huge pages where it is
//! large, and never gives memory back.
//!
//! A large `Vec` comes from `mmap` 16 bytes past a page start, so every 64-byte vector of a
//! packed panel would straddle two cache lines: a split load in every micro-kernel step and a
//! split store in every transform. Offsetting into a slightly larger `Vec` avoids that.
//! Layers of different sizes share one scratch; a `Vec::resize` would zero megabytes every
//! time a larger layer follows a smaller one, so a length that shrinks and grows again here
//! keeps the old floats instead.

/// Floats per cache line (and per AVX-512 vector).
const LINE: usize = 16;

#[derive(Clone, Debug, Default)]
pub struct AlignedBuf {
    raw: Vec<f32>,
    off: usize,
    len: usize,
}

impl AlignedBuf {
    /// `len` zeros.
    pub fn zeroed(len: usize) -> Self {
        let mut b = Self::default();
        b.resize(len);
        b
    }

    /// Sets the length to `len`, keeping the first floats. Floats never used before are
    /// zero; floats a longer earlier length used keep their values (scratch needs no zeros).
    pub fn resize(&mut self, len: usize) {
        if self.off + len > self.raw.len() {
            let mut raw = vec![0.0f32; len + LINE];
            // Fresh zeroed memory is mapped lazily, so the advice still takes: the transform
            // buffers span megabytes, more than 4 KB pages' TLB reach.
            vo_core::memory::advise_huge_pages(&mut raw);
            let off = raw.as_ptr().align_offset(LINE * 4).min(LINE);
            let keep = self.len.min(len);
            raw[off..off + keep].copy_from_slice(&self[..keep]);
            (self.raw, self.off) = (raw, off);
        }
        self.len = len;
    }
}

impl std::ops::Deref for AlignedBuf {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.raw[self.off..self.off + self.len]
    }
}

impl std::ops::DerefMut for AlignedBuf {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.raw[self.off..self.off + self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_on_a_cache_line_and_keeps_its_contents_when_it_grows() {
        let mut b = AlignedBuf::zeroed(5);
        b.copy_from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        for len in [3, 1000, 100_000, 7] {
            b.resize(len);
            assert_eq!(b.len(), len);
            assert_eq!(b.as_ptr() as usize % 64, 0, "len {len}");
            assert_eq!(&b[..3], &[1.0, 2.0, 3.0]);
        }
        assert!(b[5..].iter().all(|&v| v == 0.0), "floats never used are zero");
        b.resize(5);
        assert_eq!(&b[3..], &[0.0, 0.0], "shrunk to 3 and grown again: kept, not re-zeroed");
    }
}
