//! The model's input geometry and normalisation.

use crate::{Error, Result};

/// Network input size. New models use multiples of 64 (conv6 has stride 64; the paper's rule,
/// enforced by [`FrameSize::new`]); weights trained elsewhere at other sizes, such as
/// DeepVO-pytorch's 608 x 184, load through [`FrameSize::any`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct FrameSize {
    pub width: usize,
    pub height: usize,
}

impl FrameSize {
    pub fn new(width: usize, height: usize) -> Result<Self> {
        let bad = |reason| Err(Error::FrameSize { width, height, reason });
        if width == 0 || height == 0 {
            return bad("width and height must be positive");
        }
        if !width.is_multiple_of(64) || !height.is_multiple_of(64) {
            return bad("width and height must be multiples of 64");
        }
        if width > 8192 || height > 8192 {
            return bad("width and height must be at most 8192");
        }
        Ok(Self { width, height })
    }

    /// Any size from 64 to 8192 a side: the encoder's arithmetic is defined there.
    pub fn any(width: usize, height: usize) -> Result<Self> {
        if !(64..=8192).contains(&width) || !(64..=8192).contains(&height) {
            return Err(Error::FrameSize {
                width,
                height,
                reason: "width and height must be between 64 and 8192",
            });
        }
        Ok(Self { width, height })
    }

    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Floats in one CHW frame (3 channels).
    pub fn frame_len(&self) -> usize {
        3 * self.pixels()
    }

    /// Floats in a stacked pair (6 channels), the CNN's input.
    pub fn pair_len(&self) -> usize {
        6 * self.pixels()
    }
}

impl std::fmt::Display for FrameSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// Per-channel (R, G, B) normalisation applied to `p / 255` (or `p / 65535` for 16-bit).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

impl Normalization {
    /// `x = p / 255`, no centring.
    pub const UNIT: Normalization = Normalization {
        mean: [0.0; 3],
        std: [1.0; 3],
    };

    pub fn new(mean: [f32; 3], std: [f32; 3]) -> Result<Self> {
        if mean.iter().chain(std.iter()).any(|v| !v.is_finite()) || std.iter().any(|s| *s <= 0.0) {
            return Err(Error::Invalid(format!(
                "normalisation needs finite means and positive stds, got mean {mean:?} std {std:?}"
            )));
        }
        Ok(Self { mean, std })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_validated() {
        assert_eq!(
            FrameSize::new(608, 192).unwrap_err().to_string(),
            "invalid frame size 608 x 192: width and height must be multiples of 64"
        );
        assert!(FrameSize::new(0, 64).is_err());
        let s = FrameSize::new(640, 192).unwrap();
        assert_eq!(s.pair_len(), 6 * 640 * 192);
        assert!(Normalization::new([0.5; 3], [0.0, 1.0, 1.0]).is_err());
    }
}
