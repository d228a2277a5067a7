//! The horizontal pass of the resample: one input row into `C` rows of output samples.
//!
//! The portable version sums each output's taps in order. The SIMD versions compute 16
//! (AVX-512) or 8 (AVX2) outputs at once, gathering their taps from the row widened to f32,
//! with zero weights past an output's last tap. Each product and sum is the portable one's in
//! the same order (a multiply, then an add; an added `0 · p` changes no sum of non-negative
//! terms), so the frames are the same bit for bit on every CPU.

use super::resize::AxisWeights;

/// The resampler's horizontal pass: its axis weights, and the gather tables its SIMD version
/// uses.
pub(super) struct Horizontal {
    pub wx: AxisWeights,
    simd: Simd,
    /// Most taps of any output.
    taps: usize,
    /// `idx[j * ow + ox]`: the pixel of tap j of output ox (clamped to the row).
    idx: Vec<i32>,
    /// `w[j * ow + ox]`: its weight, 0 past the output's taps.
    w: Vec<f32>,
    /// The row widened to f32, `C` samples per pixel.
    wide: Vec<f32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Simd {
    None,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    /// From vo-core's detector (`VO_ISA` lowers it).
    fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            match vo_core::Isa::selected() {
                vo_core::Isa::Avx512 => return Simd::Avx512,
                vo_core::Isa::Avx2 => return Simd::Avx2,
                vo_core::Isa::Generic => {}
            }
        }
        Simd::None
    }

    /// Outputs per SIMD step.
    fn lanes(self) -> usize {
        match self {
            Simd::None => 1,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => 8,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => 16,
        }
    }
}

impl Horizontal {
    pub fn new(wx: AxisWeights) -> Self {
        Self::with(wx, Simd::detected())
    }

    fn with(wx: AxisWeights, simd: Simd) -> Self {
        let ow = wx.dst;
        let taps = (0..ow).map(|i| wx.row(i).1.len()).max().unwrap_or(0);
        let mut idx = vec![0i32; taps * ow];
        let mut w = vec![0.0f32; taps * ow];
        for ox in 0..ow {
            let (lo, ws) = wx.row(ox);
            for j in 0..taps {
                idx[j * ow + ox] = (lo + j).min(wx.src - 1) as i32;
                w[j * ow + ox] = ws.get(j).copied().unwrap_or(0.0);
            }
        }
        Self {
            wx,
            simd,
            taps,
            idx,
            w,
            wide: Vec::new(),
        }
    }

    /// `row` (`stride` samples per pixel, the first `C` used) resampled by `self.wx` and scaled
    /// into `dst[c * ow + ox]`.
    pub fn run<T: Copy + Into<f32>, const C: usize>(&mut self, row: &[T], stride: usize, scale: f32, dst: &mut [f32]) {
        let ow = self.wx.dst;
        let lanes = self.simd.lanes();
        let simd_end = if lanes > 1 { ow / lanes * lanes } else { 0 };
        if simd_end > 0 {
            self.wide.resize(self.wx.src * C, 0.0);
            if stride == C {
                // One flat conversion the compiler vectorises.
                for (v, p) in self.wide.iter_mut().zip(row) {
                    *v = (*p).into();
                }
            } else {
                for (x, px) in self.wide.chunks_exact_mut(C).enumerate() {
                    for (c, v) in px.iter_mut().enumerate() {
                        *v = row[x * stride + c].into();
                    }
                }
            }
            // SAFETY: the ISA was detected; the tables hold `taps x ow` entries whose pixels
            // lie in the row, and `dst` holds `C` rows of `ow`.
            unsafe { self.simd_part::<C>(ow, simd_end, scale, dst) };
        }
        portable::<T, C>(row, stride, &self.wx, scale, dst, simd_end..ow);
    }

    /// # Safety
    /// As in [`Horizontal::run`]: `self.wide` holds the row, `dst` `C x ow` floats.
    unsafe fn simd_part<const C: usize>(&self, ow: usize, end: usize, scale: f32, dst: &mut [f32]) {
        assert!(dst.len() >= C * ow && self.w.len() >= self.taps * ow);
        match self.simd {
            Simd::None => {}
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the caller's contract.
            Simd::Avx2 => unsafe { x86::avx2::<C>(self, ow, end, scale, dst) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the caller's contract.
            Simd::Avx512 => unsafe { x86::avx512::<C>(self, ow, end, scale, dst) },
        }
    }
}

/// Outputs `oxs` of one row, each sum in tap order: the oracle, and the tail past the last
/// whole SIMD step.
fn portable<T: Copy + Into<f32>, const C: usize>(
    row: &[T],
    stride: usize,
    wx: &AxisWeights,
    scale: f32,
    dst: &mut [f32],
    oxs: std::ops::Range<usize>,
) {
    let ow = wx.dst;
    for ox in oxs {
        let (lo, ws) = wx.row(ox);
        let mut acc = [0.0f32; C];
        for (j, wj) in ws.iter().enumerate() {
            let p = &row[(lo + j) * stride..(lo + j) * stride + C];
            for c in 0..C {
                acc[c] += wj * p[c].into();
            }
        }
        for c in 0..C {
            dst[c * ow + ox] = acc[c] * scale;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Horizontal;
    use std::arch::x86_64::*;

    /// # Safety
    /// AVX2 present; `h.wide` holds the row; `dst` holds `C x ow`; `end` a multiple of 8.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn avx2<const C: usize>(h: &Horizontal, ow: usize, end: usize, scale: f32, dst: &mut [f32]) {
        let (src, s) = (h.wide.as_ptr(), _mm256_set1_ps(scale));
        let cs = _mm256_set1_epi32(C as i32);
        for ox in (0..end).step_by(8) {
            let mut acc = [_mm256_setzero_ps(); C];
            for j in 0..h.taps {
                // SAFETY: inside the tables (j < taps, ox + 8 ≤ ow); gathered pixels < src.
                unsafe {
                    let at = j * ow + ox;
                    let w = _mm256_loadu_ps(h.w.as_ptr().add(at));
                    let base = _mm256_mullo_epi32(_mm256_loadu_si256(h.idx.as_ptr().add(at).cast()), cs);
                    for (c, a) in acc.iter_mut().enumerate() {
                        let i = _mm256_add_epi32(base, _mm256_set1_epi32(c as i32));
                        *a = _mm256_add_ps(*a, _mm256_mul_ps(w, _mm256_i32gather_ps::<4>(src, i)));
                    }
                }
            }
            for (c, a) in acc.iter().enumerate() {
                // SAFETY: row c of dst, outputs ox..ox + 8 < ow.
                unsafe { _mm256_storeu_ps(dst.as_mut_ptr().add(c * ow + ox), _mm256_mul_ps(*a, s)) };
            }
        }
    }

    /// # Safety
    /// As [`avx2`], for AVX-512F and `end` a multiple of 16.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn avx512<const C: usize>(h: &Horizontal, ow: usize, end: usize, scale: f32, dst: &mut [f32]) {
        let (src, s) = (h.wide.as_ptr(), _mm512_set1_ps(scale));
        let cs = _mm512_set1_epi32(C as i32);
        for ox in (0..end).step_by(16) {
            let mut acc = [_mm512_setzero_ps(); C];
            for j in 0..h.taps {
                // SAFETY: as in `avx2`, 16 outputs.
                unsafe {
                    let at = j * ow + ox;
                    let w = _mm512_loadu_ps(h.w.as_ptr().add(at));
                    let base = _mm512_mullo_epi32(_mm512_loadu_si512(h.idx.as_ptr().add(at).cast()), cs);
                    for (c, a) in acc.iter_mut().enumerate() {
                        let i = _mm512_add_epi32(base, _mm512_set1_epi32(c as i32));
                        *a = _mm512_add_ps(*a, _mm512_mul_ps(w, _mm512_i32gather_ps::<4>(i, src)));
                    }
                }
            }
            for (c, a) in acc.iter().enumerate() {
                // SAFETY: row c of dst, outputs ox..ox + 16 ≤ ow.
                unsafe { _mm512_storeu_ps(dst.as_mut_ptr().add(c * ow + ox), _mm512_mul_ps(*a, s)) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn every_simd() -> Vec<Simd> {
        let mut v = vec![Simd::None];
        #[cfg(target_arch = "x86_64")]
        {
            if vo_core::Isa::Avx2.available() {
                v.push(Simd::Avx2);
            }
            if vo_core::Isa::Avx512.available() {
                v.push(Simd::Avx512);
            }
        }
        v
    }

    fn check<T: Copy + Into<f32>, const C: usize>(row: &[T], stride: usize, wx: &AxisWeights, scale: f32) {
        let mut want = vec![0.0f32; C * wx.dst];
        portable::<T, C>(row, stride, wx, scale, &mut want, 0..wx.dst);
        for simd in every_simd() {
            let mut got = vec![f32::NAN; C * wx.dst];
            Horizontal::with(wx.clone(), simd).run::<T, C>(row, stride, scale, &mut got);
            let same = got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{simd:?}: {} -> {} x {C} (stride {stride})", wx.src, wx.dst);
        }
    }

    /// Shrinking, enlarging and odd sizes, grey and colour, 8 and 16 bits, alpha skipped:
    /// every SIMD version gives the portable bits.
    #[test]
    fn simd_gives_the_portable_bits() {
        let mut rng = SplitMix64::new(5);
        for (src, dst) in [
            (1216, 608),
            (1241, 608),
            (1226, 640),
            (100, 320),
            (37, 17),
            (16, 16),
            (640, 7),
        ] {
            let wx = AxisWeights::new(src, dst);
            let bytes: Vec<u8> = (0..src * 4).map(|_| (rng.next_u64() % 256) as u8).collect();
            let words: Vec<u16> = (0..src * 4).map(|_| (rng.next_u64() % 65536) as u16).collect();
            check::<u8, 3>(&bytes[..src * 3], 3, &wx, 1.0 / 255.0);
            check::<u8, 3>(&bytes, 4, &wx, 1.0 / 255.0);
            check::<u8, 1>(&bytes[..src], 1, &wx, 1.0 / 255.0);
            check::<u8, 1>(&bytes[..src * 2], 2, &wx, 1.0 / 255.0);
            check::<u16, 3>(&words[..src * 3], 3, &wx, 1.0 / 65535.0);
            check::<u16, 1>(&words[..src], 1, &wx, 1.0 / 65535.0);
        }
    }
}
