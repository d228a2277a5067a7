//! Whether an image file has been written to its end: a PNG's last chunk is IEND, a JPEG's
//! last marker EOI. A camera driver that writes frames in place writes the end last, so a file
//! that ends so is complete without waiting for its size to stay still.

use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// The IEND chunk: length 0, type, CRC.
const PNG_END: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];
const JPEG_END: [u8; 2] = [0xFF, 0xD9];

/// `true` when the file ends with a PNG's IEND chunk or a JPEG's EOI marker; `false` when it
/// does not (or cannot be read: the caller then waits as for any other file).
pub fn ends_complete(path: &Path) -> bool {
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let mut tail = [0u8; 12];
    let n = match f.metadata() {
        Ok(m) if m.len() >= 12 => 12,
        Ok(m) if m.len() >= 2 => m.len() as usize,
        _ => return false,
    };
    if f.seek(SeekFrom::End(-(n as i64))).is_err() || f.read_exact(&mut tail[..n]).is_err() {
        return false;
    }
    tail[..n] == PNG_END || tail[n - 2..n] == JPEG_END
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_png_or_jpeg_ends_complete_and_a_cut_one_does_not() {
        let d = tempfile::tempdir().unwrap();
        let img = image::RgbImage::from_fn(20, 10, |x, y| image::Rgb([x as u8 * 9, y as u8 * 20, 7]));
        for (name, fmt) in [("a.png", image::ImageFormat::Png), ("a.jpg", image::ImageFormat::Jpeg)] {
            let p = d.path().join(name);
            img.save_with_format(&p, fmt).unwrap();
            assert!(ends_complete(&p), "{name}");
            let bytes = std::fs::read(&p).unwrap();
            for cut in [1, 5, bytes.len() / 2, bytes.len() - 1] {
                std::fs::write(&p, &bytes[..cut]).unwrap();
                assert!(!ends_complete(&p), "{name} cut at {cut}");
            }
        }
        assert!(!ends_complete(&d.path().join("missing.png")));
    }
}
