//! A received image as the bytes of an image file: raw encodings losslessly as PNG (so the
//! same pixels decode to the same frame as `vo-infer` gets from the PNG they came from),
//! compressed ones as they came. What cannot become an image is a refusal, with its reason.

use super::msgs::{CompressedImage, Image};

/// File bytes and the extension they go under, or why not.
pub fn from_raw(m: &Image) -> Result<(Vec<u8>, &'static str), String> {
    let (channels, depth) = match m.encoding.as_str() {
        "rgb8" | "bgr8" => (3, 1),
        "rgba8" | "bgra8" => (4, 1),
        "mono8" => (1, 1),
        "mono16" => (1, 2),
        e => {
            return Err(format!(
                "encoding {e:?} is not one of rgb8, bgr8, rgba8, bgra8, mono8, mono16"
            ));
        }
    };
    let (w, h) = (m.width as usize, m.height as usize);
    let row = w * channels * depth;
    if w == 0 || h == 0 || (m.step as usize) < row {
        return Err(format!("{w} x {h} {} with a row step of {} bytes", m.encoding, m.step));
    }
    let need = (m.step as usize) * (h - 1) + row;
    if m.data.len() < need {
        return Err(format!(
            "{} bytes of data where {w} x {h} {} needs {need}: truncated",
            m.data.len(),
            m.encoding
        ));
    }
    let mut px = Vec::with_capacity(row * h);
    for y in 0..h {
        let r = &m.data[y * m.step as usize..][..row];
        match m.encoding.as_str() {
            "bgr8" | "bgra8" => r.chunks_exact(channels).for_each(|p| {
                px.extend_from_slice(&[p[2], p[1], p[0]]);
                px.extend_from_slice(&p[3..]);
            }),
            // The encoder takes 16-bit samples in this machine's byte order.
            "mono16" => r.chunks_exact(2).for_each(|p| {
                let v = if m.is_bigendian == 0 {
                    u16::from_le_bytes([p[0], p[1]])
                } else {
                    u16::from_be_bytes([p[0], p[1]])
                };
                px.extend_from_slice(&v.to_ne_bytes());
            }),
            _ => px.extend_from_slice(r),
        }
    }
    let color = match (channels, depth) {
        (3, _) => image::ExtendedColorType::Rgb8,
        (4, _) => image::ExtendedColorType::Rgba8,
        (1, 1) => image::ExtendedColorType::L8,
        _ => image::ExtendedColorType::L16,
    };
    let mut out = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new_with_quality(
            &mut out,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Adaptive,
        ),
        &px,
        m.width,
        m.height,
        color,
    )
    .map_err(|e| format!("cannot encode as PNG: {e}"))?;
    Ok((out, "png"))
}

/// A `CompressedImage`'s bytes under the extension its format names.
pub fn from_compressed(m: &CompressedImage) -> Result<(Vec<u8>, &'static str), String> {
    let f = m.format.to_ascii_lowercase();
    let ext = if f.contains("png") {
        "png"
    } else if f.contains("jpeg") || f.contains("jpg") {
        "jpg"
    } else {
        return Err(format!("compressed format {:?} is neither png nor jpeg", m.format));
    };
    if m.data.is_empty() {
        return Err("an empty compressed image".into());
    }
    Ok((m.data.clone(), ext))
}

/// The image file at `path` shrunk to at most `max` pixels on its longer side, as JPEG (what
/// `--mcap-images` records: enough to see the scene, small beside the poses).
pub fn thumbnail(path: &std::path::Path, max: u32) -> Result<Vec<u8>, String> {
    let img = image::open(path).map_err(|e| e.to_string())?;
    let small = if img.width().max(img.height()) > max {
        img.resize(max, max, image::imageops::FilterType::Triangle)
    } else {
        img
    };
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85)
        .encode_image(&small.to_rgb8())
        .map_err(|e| e.to_string())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded(bytes: &[u8]) -> image::DynamicImage {
        image::load_from_memory(bytes).unwrap()
    }

    #[test]
    fn raw_encodings_keep_their_pixels_and_bad_ones_are_refused() {
        let rgb = Image {
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            step: 7, // a padded row
            data: vec![1, 2, 3, 4, 5, 6, 0, 7, 8, 9, 10, 11, 12],
            ..Default::default()
        };
        let (png, ext) = from_raw(&rgb).unwrap();
        assert_eq!(ext, "png");
        assert_eq!(
            decoded(&png).to_rgb8().into_raw(),
            vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
        );
        let bgr = Image {
            encoding: "bgr8".into(),
            step: 6,
            data: vec![3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10],
            ..rgb.clone()
        };
        assert_eq!(
            decoded(&from_raw(&bgr).unwrap().0).to_rgb8().into_raw(),
            vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
        );
        let mono16 = Image {
            encoding: "mono16".into(),
            step: 4,
            data: vec![0x34, 0x12, 0, 1, 2, 0, 3, 0],
            ..rgb.clone()
        };
        assert_eq!(
            decoded(&from_raw(&mono16).unwrap().0).to_luma16().into_raw(),
            vec![0x1234, 0x0100, 2, 3]
        );
        assert!(
            from_raw(&Image {
                encoding: "yuv422".into(),
                ..rgb.clone()
            })
            .unwrap_err()
            .contains("yuv422")
        );
        assert!(
            from_raw(&Image {
                data: vec![0; 5],
                ..rgb.clone()
            })
            .unwrap_err()
            .contains("truncated")
        );
        assert!(from_raw(&Image { step: 2, ..rgb }).is_err());
        let c = CompressedImage {
            format: "rgb8; jpeg compressed bgr8".into(),
            data: vec![1],
            ..Default::default()
        };
        assert_eq!(from_compressed(&c).unwrap().1, "jpg");
        assert!(
            from_compressed(&CompressedImage {
                format: "tiff".into(),
                ..c
            })
            .is_err()
        );
    }
}
