//! Image file → normalised CHW f32, written into the caller's slice.

use super::horizontal::Horizontal;
use super::resize::AxisWeights;
use super::size::{FrameSize, Normalization};
use crate::{Error, Result};
use image::{DynamicImage, ImageReader};
use std::io::Cursor;
use std::path::Path;

/// Refuses images whose header promises more than this (decompression bombs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecodeLimits {
    pub max_width: u32,
    pub max_height: u32,
    pub max_bytes: u64,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self {
            max_width: 16384,
            max_height: 16384,
            max_bytes: 512 << 20,
        }
    }
}

impl DecodeLimits {
    /// A PNG or JPEG file's bytes decoded within these limits (anything else, or more than
    /// they allow, is an error naming the file): the one gate every decoder of camera files uses.
    pub fn decode(&self, path: &Path, bytes: &[u8]) -> Result<DynamicImage> {
        let decode_err = |msg: String| Error::Decode {
            path: path.to_owned(),
            msg,
        };
        let mut reader = ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| decode_err(e.to_string()))?;
        match reader.format() {
            Some(image::ImageFormat::Png | image::ImageFormat::Jpeg) => {}
            Some(f) => return Err(decode_err(format!("{f:?} images are not supported (PNG or JPEG)"))),
            None => {
                let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
                return Err(decode_err(format!("not a PNG or JPEG file (starts with bytes {head})")));
            }
        }
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(self.max_width);
        limits.max_image_height = Some(self.max_height);
        limits.max_alloc = Some(self.max_bytes);
        reader.limits(limits);
        reader.decode().map_err(|e| match e {
            image::ImageError::Limits(l) => decode_err(format!(
                "refused: image exceeds the decode limits ({} x {} px, {} MiB): {l}",
                self.max_width,
                self.max_height,
                self.max_bytes >> 20
            )),
            other => decode_err(other.to_string()),
        })
    }
}

/// What was in the file, for logs and event records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecodedFrame {
    pub width: u32,
    pub height: u32,
    /// Colour channels in the file (1 grey, 3 RGB; alpha is ignored).
    pub channels: u8,
    pub bit_depth: u8,
}

/// Reusable decoder: holds the resampling weights and scratch so steady-state decoding of
/// same-sized frames allocates only what the codec itself needs.
pub struct FrameDecoder {
    size: FrameSize,
    norm: Normalization,
    limits: DecodeLimits,
    weights: Option<(Horizontal, AxisWeights)>,
    scratch: Vec<f32>,
}

#[derive(Clone, Copy)]
enum Pixels<'a> {
    U8(&'a [u8]),
    U16(&'a [u16]),
}

impl FrameDecoder {
    pub fn new(size: FrameSize, norm: Normalization) -> Self {
        Self {
            size,
            norm,
            limits: DecodeLimits::default(),
            weights: None,
            scratch: Vec::new(),
        }
    }

    pub fn with_limits(mut self, limits: DecodeLimits) -> Self {
        self.limits = limits;
        self
    }

    pub fn size(&self) -> FrameSize {
        self.size
    }

    /// Decodes `path` into `out` (`3 * H * W` floats, CHW).
    pub fn decode_file(&mut self, path: &Path, out: &mut [f32]) -> Result<DecodedFrame> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        self.decode_bytes(path, &bytes, out)
    }

    /// Decodes an in-memory file; `path` names it in errors.
    pub fn decode_bytes(&mut self, path: &Path, bytes: &[u8], out: &mut [f32]) -> Result<DecodedFrame> {
        let expected = self.size.frame_len();
        if out.len() != expected {
            return Err(Error::BufferLen {
                expected,
                found: out.len(),
            });
        }
        if bytes.is_empty() {
            return Err(Error::Empty { path: path.to_owned() });
        }
        let img = self.limits.decode(path, bytes)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let info = |channels: u8, bit_depth: u8| DecodedFrame {
            width: w as u32,
            height: h as u32,
            channels,
            bit_depth,
        };
        match &img {
            DynamicImage::ImageLuma8(b) => {
                self.resample(Pixels::U8(b.as_raw()), w, h, 1, 1, out);
                Ok(info(1, 8))
            }
            DynamicImage::ImageLumaA8(b) => {
                self.resample(Pixels::U8(b.as_raw()), w, h, 2, 1, out);
                Ok(info(1, 8))
            }
            DynamicImage::ImageRgb8(b) => {
                self.resample(Pixels::U8(b.as_raw()), w, h, 3, 3, out);
                Ok(info(3, 8))
            }
            DynamicImage::ImageRgba8(b) => {
                self.resample(Pixels::U8(b.as_raw()), w, h, 4, 3, out);
                Ok(info(3, 8))
            }
            DynamicImage::ImageLuma16(b) => {
                self.resample(Pixels::U16(b.as_raw()), w, h, 1, 1, out);
                Ok(info(1, 16))
            }
            DynamicImage::ImageLumaA16(b) => {
                self.resample(Pixels::U16(b.as_raw()), w, h, 2, 1, out);
                Ok(info(1, 16))
            }
            DynamicImage::ImageRgb16(b) => {
                self.resample(Pixels::U16(b.as_raw()), w, h, 3, 3, out);
                Ok(info(3, 16))
            }
            DynamicImage::ImageRgba16(b) => {
                self.resample(Pixels::U16(b.as_raw()), w, h, 4, 3, out);
                Ok(info(3, 16))
            }
            other => {
                let rgb = other.to_rgb16();
                self.resample(Pixels::U16(rgb.as_raw()), w, h, 3, 3, out);
                Ok(info(3, 16))
            }
        }
    }

    /// Separable resample from an interleaved buffer with `stride` samples per pixel, of which
    /// the first `colours` are used (1 = grey, replicated to RGB). Output rows one at a time
    /// from a ring of horizontally resampled input rows (each computed once), so the scratch is
    /// a few rows, not a frame: a decoding thread beside the CNN keeps out of its caches.
    fn resample(&mut self, px: Pixels<'_>, w: usize, h: usize, stride: usize, colours: usize, out: &mut [f32]) {
        let FrameSize { width: ow, height: oh } = self.size;
        let fresh = match &self.weights {
            Some((hx, wy)) => hx.wx.src != w || wy.src != h,
            None => true,
        };
        if fresh {
            self.weights = Some((Horizontal::new(AxisWeights::new(w, ow)), AxisWeights::new(h, oh)));
        }
        let (hx, wy) = self.weights.as_mut().expect("weights just set");
        // A window has at most `wy.stride` consecutive rows: slot `y % slots` holds row y.
        let slots = wy.stride;
        self.scratch.resize(slots * colours * ow + ow, 0.0);
        let (ring, line) = self.scratch.split_at_mut(slots * colours * ow);
        let mut held = vec![usize::MAX; slots];
        let scale = match px {
            Pixels::U8(_) => 1.0 / 255.0,
            Pixels::U16(_) => 1.0 / 65535.0,
        };
        let plane = ow * oh;
        for oy in 0..oh {
            let (lo, ws) = wy.row(oy);
            for y in lo..lo + ws.len() {
                let slot = y % slots;
                if held[slot] != y {
                    let dst = &mut ring[slot * colours * ow..(slot + 1) * colours * ow];
                    let row = y * w * stride..(y + 1) * w * stride;
                    match (px, colours) {
                        (Pixels::U8(d), 1) => hx.run::<u8, 1>(&d[row], stride, scale, dst),
                        (Pixels::U8(d), _) => hx.run::<u8, 3>(&d[row], stride, scale, dst),
                        (Pixels::U16(d), 1) => hx.run::<u16, 1>(&d[row], stride, scale, dst),
                        (Pixels::U16(d), _) => hx.run::<u16, 3>(&d[row], stride, scale, dst),
                    }
                    held[slot] = y;
                }
            }
            for c in 0..colours {
                line.iter_mut().for_each(|v| *v = 0.0);
                for (j, wj) in ws.iter().enumerate() {
                    let slot = (lo + j) % slots;
                    let src = &ring[(slot * colours + c) * ow..(slot * colours + c + 1) * ow];
                    for (l, s) in line.iter_mut().zip(src) {
                        *l += wj * s;
                    }
                }
                let targets: &[usize] = if colours == 1 { &[0, 1, 2] } else { &[c] };
                for &oc in targets {
                    let (m, inv_s) = (self.norm.mean[oc], 1.0 / self.norm.std[oc]);
                    let dst = &mut out[oc * plane + oy * ow..oc * plane + (oy + 1) * ow];
                    for (d, l) in dst.iter_mut().zip(line.iter()) {
                        *d = (l - m) * inv_s;
                    }
                }
            }
        }
    }
}

/// Stacks frame k and k+1 on channels: `out = [prev (3 x H x W), next (3 x H x W)]`.
pub fn stack_pair(prev: &[f32], next: &[f32], out: &mut [f32]) -> Result<()> {
    if prev.len() != next.len() || out.len() != 2 * prev.len() {
        return Err(Error::BufferLen {
            expected: 2 * prev.len(),
            found: out.len(),
        });
    }
    out[..prev.len()].copy_from_slice(prev);
    out[prev.len()..].copy_from_slice(next);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, Luma, Rgb};

    fn png_bytes(img: DynamicImage) -> Vec<u8> {
        let mut v = Vec::new();
        img.write_to(&mut Cursor::new(&mut v), image::ImageFormat::Png).unwrap();
        v
    }

    #[test]
    fn identity_size_reproduces_pixels_and_normalises() {
        let size = FrameSize::new(64, 64).unwrap();
        let img = ImageBuffer::from_fn(64, 64, |x, y| Rgb([(x * 4) as u8, (y * 4) as u8, 200u8]));
        let bytes = png_bytes(DynamicImage::ImageRgb8(img));
        let norm = Normalization::new([0.5, 0.25, 0.0], [0.5, 2.0, 1.0]).unwrap();
        let mut dec = FrameDecoder::new(size, norm);
        let mut out = vec![0.0; size.frame_len()];
        let info = dec.decode_bytes(Path::new("a.png"), &bytes, &mut out).unwrap();
        assert_eq!((info.width, info.channels, info.bit_depth), (64, 3, 8));
        let at = |c: usize, y: usize, x: usize| out[c * 4096 + y * 64 + x];
        assert!((at(0, 3, 10) - (40.0 / 255.0 - 0.5) / 0.5).abs() < 1e-6);
        assert!((at(1, 3, 10) - (12.0 / 255.0 - 0.25) / 2.0).abs() < 1e-6);
        assert!((at(2, 9, 9) - 200.0 / 255.0).abs() < 1e-6);
    }

    #[test]
    fn sixteen_bit_grey_is_replicated() {
        let size = FrameSize::new(64, 64).unwrap();
        let img = ImageBuffer::from_fn(128, 128, |_, _| Luma([65535u16 / 5]));
        let bytes = png_bytes(DynamicImage::ImageLuma16(img));
        let mut dec = FrameDecoder::new(size, Normalization::UNIT);
        let mut out = vec![0.0; size.frame_len()];
        let info = dec.decode_bytes(Path::new("g16.png"), &bytes, &mut out).unwrap();
        assert_eq!((info.channels, info.bit_depth), (1, 16));
        assert!(out.iter().all(|v| (v - 0.2).abs() < 1e-5));
    }

    #[test]
    fn bad_files_are_typed_errors_naming_the_file() {
        let size = FrameSize::new(64, 64).unwrap();
        let mut dec = FrameDecoder::new(size, Normalization::UNIT);
        let mut out = vec![0.0; size.frame_len()];
        let p = Path::new("cam/000007.png");
        assert!(matches!(dec.decode_bytes(p, &[], &mut out), Err(Error::Empty { .. })));
        let e = dec.decode_bytes(p, b"hello, I am text\n", &mut out).unwrap_err();
        assert!(
            matches!(e, Error::Decode { .. }) && e.to_string().contains("cam/000007.png"),
            "{e}"
        );
        let full = png_bytes(DynamicImage::ImageRgb8(ImageBuffer::from_fn(64, 64, |x, _| {
            Rgb([x as u8; 3])
        })));
        let e = dec.decode_bytes(p, &full[..full.len() / 2], &mut out).unwrap_err();
        assert!(matches!(e, Error::Decode { .. }), "{e}");
        let mut small = vec![0.0; 10];
        assert!(matches!(
            dec.decode_bytes(p, &full, &mut small),
            Err(Error::BufferLen { .. })
        ));
        let mut tiny = FrameDecoder::new(size, Normalization::UNIT).with_limits(DecodeLimits {
            max_width: 32,
            max_height: 32,
            max_bytes: 1 << 20,
        });
        let e = tiny.decode_bytes(p, &full, &mut out).unwrap_err().to_string();
        assert!(e.contains("refused"), "{e}");
    }

    #[test]
    fn stacking() {
        let a = [1.0, 2.0];
        let b = [3.0, 4.0];
        let mut o = [0.0; 4];
        stack_pair(&a, &b, &mut o).unwrap();
        assert_eq!(o, [1.0, 2.0, 3.0, 4.0]);
        assert!(stack_pair(&a, &b, &mut [0.0; 3]).is_err());
    }
}
