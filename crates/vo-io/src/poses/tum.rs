//! TUM RGB-D trajectory files: `timestamp tx ty tz qx qy qz qw`, `#` comments.

use super::number::{fmt_f64, parse_floats, read_text};
use crate::geometry::Quat;
use crate::{Error, Result, Se3};
use std::io::Write;
use std::path::Path;

/// One TUM row, kept as written so that a round trip is exact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TumPose {
    pub stamp: f64,
    pub t: [f64; 3],
    pub q: Quat,
}

impl TumPose {
    pub fn from_se3(stamp: f64, pose: &Se3) -> Self {
        Self {
            stamp,
            t: pose.t,
            q: Quat::from_matrix(&pose.r),
        }
    }

    pub fn to_se3(&self) -> Se3 {
        Se3::new(self.q.to_matrix(), self.t)
    }
}

pub fn read_tum(path: &Path) -> Result<Vec<TumPose>> {
    let text = read_text(path)?;
    parse_tum(path, &text)
}

pub fn parse_tum(path: &Path, text: &str) -> Result<Vec<TumPose>> {
    let mut out: Vec<TumPose> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let v = parse_floats(path, line_no, trimmed)?;
        if v.len() != 8 {
            return Err(Error::parse(
                path,
                line_no,
                format!("expected 8 values (t tx ty tz qx qy qz qw), found {}", v.len()),
            ));
        }
        let q = Quat {
            x: v[4],
            y: v[5],
            z: v[6],
            w: v[7],
        };
        let n = q.norm();
        if n.is_nan() || n <= 1e-6 {
            return Err(Error::parse(path, line_no, format!("quaternion has norm {n}")));
        }
        if let Some(prev) = out.last()
            && v[0] < prev.stamp
        {
            return Err(Error::parse(
                path,
                line_no,
                format!("timestamp {} goes back in time", v[0]),
            ));
        }
        out.push(TumPose {
            stamp: v[0],
            t: [v[1], v[2], v[3]],
            q,
        });
    }
    if out.is_empty() {
        return Err(Error::Empty { path: path.to_owned() });
    }
    Ok(out)
}

pub fn format_tum_row(p: &TumPose) -> String {
    [p.stamp, p.t[0], p.t[1], p.t[2], p.q.x, p.q.y, p.q.z, p.q.w]
        .iter()
        .map(|v| fmt_f64(*v))
        .collect::<Vec<_>>()
        .join(" ")
}

pub fn write_tum(path: &Path, poses: &[TumPose]) -> Result<()> {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for p in poses {
        out.push_str(&format_tum_row(p));
        out.push('\n');
    }
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(out.as_bytes()).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROWS: &str = "# ground truth\n1311868164.363181 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000 1.000000000\n\
1311868164.399026 -0.000501930 0.001013860 -0.002009786 -0.002076182 -0.001070608 -0.000762749 0.999996960\n";

    #[test]
    fn round_trip_is_exact() {
        let a = parse_tum(Path::new("t"), ROWS).unwrap();
        assert_eq!(a.len(), 2);
        assert_eq!(a[1].stamp, 1311868164.399026);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("o.txt");
        write_tum(&f, &a).unwrap();
        assert_eq!(read_tum(&f).unwrap(), a);
        let s = a[1].to_se3();
        let back = TumPose::from_se3(a[1].stamp, &s);
        assert!((back.q.x - a[1].q.x / a[1].q.norm()).abs() < 1e-15);
    }

    #[test]
    fn bad_rows() {
        let p = Path::new("est.tum");
        let e = parse_tum(p, "1 2 3 4 5 6 7\n").unwrap_err().to_string();
        assert!(e.starts_with("est.tum:1:") && e.contains("found 7"), "{e}");
        let e = parse_tum(p, "# c\n1 2 3 4 0 0 0 0\n").unwrap_err().to_string();
        assert!(e.starts_with("est.tum:2:") && e.contains("norm"), "{e}");
        assert!(matches!(parse_tum(p, "# only\n").unwrap_err(), Error::Empty { .. }));
    }
}
