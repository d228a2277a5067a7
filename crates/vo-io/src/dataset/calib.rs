//! `calib.txt` (KITTI: `P0: 12 values` per line, labels optional) and `times.txt`.

use crate::poses::{parse_floats, read_text};
use crate::{Error, Result};
use std::path::Path;

/// Named 3 x 4 projection matrices, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Calib {
    pub matrices: Vec<(String, [f64; 12])>,
}

impl Calib {
    /// `(fx, fy, cx, cy)` of the first matrix.
    pub fn intrinsics(&self) -> Option<(f64, f64, f64, f64)> {
        self.matrices.first().map(|(_, p)| (p[0], p[5], p[2], p[6]))
    }
}

pub fn read_calib(path: &Path) -> Result<Calib> {
    let text = read_text(path)?;
    let mut matrices = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (name, rest) = match line.split_once(':') {
            Some((n, r)) => (n.trim().to_owned(), r),
            None => (format!("P{}", matrices.len()), line),
        };
        let v = parse_floats(path, i + 1, rest)?;
        if v.len() != 12 {
            // KITTI raw calibration also has non-projection rows (e.g. `Tr` has 12, `R0_rect` 9).
            if name.starts_with('P') {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("projection {name} needs 12 values, found {}", v.len()),
                ));
            }
            continue;
        }
        let mut a = [0.0; 12];
        a.copy_from_slice(&v);
        matrices.push((name, a));
    }
    if matrices.is_empty() {
        return Err(Error::Empty { path: path.to_owned() });
    }
    Ok(Calib { matrices })
}

/// One timestamp (seconds) per line, non-decreasing.
pub fn read_times(path: &Path) -> Result<Vec<f64>> {
    let text = read_text(path)?;
    let mut out: Vec<f64> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v = parse_floats(path, i + 1, line)?;
        if v.len() != 1 {
            return Err(Error::parse(
                path,
                i + 1,
                format!("expected one timestamp, found {} values", v.len()),
            ));
        }
        if let Some(&last) = out.last()
            && v[0] < last
        {
            return Err(Error::parse(
                path,
                i + 1,
                format!("timestamp {} goes back in time", v[0]),
            ));
        }
        out.push(v[0]);
    }
    if out.is_empty() {
        return Err(Error::Empty { path: path.to_owned() });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labelled_and_bare_calib() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("calib.txt");
        std::fs::write(
            &p,
            "P0: 707 0 601 0 0 708 183 0 0 0 1 0\nP1: 707 0 601 -379 0 707 183 0 0 0 1 0\n",
        )
        .unwrap();
        let c = read_calib(&p).unwrap();
        assert_eq!(c.matrices[1].0, "P1");
        assert_eq!(c.intrinsics(), Some((707.0, 708.0, 601.0, 183.0)));
        std::fs::write(&p, "1 0 2 0 0 1 3 0 0 0 1 0\n").unwrap();
        assert_eq!(read_calib(&p).unwrap().matrices[0].0, "P0");
        std::fs::write(&p, "P0: 1 2 3\n").unwrap();
        assert!(read_calib(&p).unwrap_err().to_string().contains("calib.txt:1"));
    }

    #[test]
    fn times() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("times.txt");
        std::fs::write(&p, "0.0\n0.1\n0.05\n").unwrap();
        assert!(read_times(&p).unwrap_err().to_string().contains("times.txt:3"));
    }
}
