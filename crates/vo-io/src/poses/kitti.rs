//! KITTI odometry pose files.

use super::number::{fmt_f64, parse_floats, read_text};
use crate::{Error, Result, Se3};
use std::io::Write;
use std::path::Path;

/// Poses of a KITTI file; `indices` is set when rows carried a leading frame index (13 values).
#[derive(Clone, Debug, PartialEq)]
pub struct KittiPoses {
    pub poses: Vec<Se3>,
    pub indices: Option<Vec<u64>>,
    /// 1-based line number of each pose, for error messages further down the line.
    pub lines: Vec<usize>,
}

pub fn read_kitti(path: &Path) -> Result<KittiPoses> {
    let text = read_text(path)?;
    parse_kitti(path, &text)
}

/// Parses KITTI text; `path` is only used to name errors. Blank and `#` lines are skipped.
pub fn parse_kitti(path: &Path, text: &str) -> Result<KittiPoses> {
    let mut poses = Vec::new();
    let mut indices: Vec<u64> = Vec::new();
    let mut lines = Vec::new();
    let mut indexed: Option<bool> = None;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let vals = parse_floats(path, line_no, trimmed)?;
        let this_indexed = match vals.len() {
            12 => false,
            13 => true,
            n => {
                return Err(Error::parse(
                    path,
                    line_no,
                    format!("expected 12 values (or 13 with a leading frame index), found {n}"),
                ));
            }
        };
        match indexed {
            None => indexed = Some(this_indexed),
            Some(prev) if prev != this_indexed => {
                return Err(Error::parse(path, line_no, "mixes rows with and without a frame index"));
            }
            _ => {}
        }
        let row: &[f64] = if this_indexed {
            let idx = vals[0];
            if idx < 0.0 || idx.fract() != 0.0 {
                return Err(Error::parse(
                    path,
                    line_no,
                    format!("frame index {idx} is not a whole number"),
                ));
            }
            let idx = idx as u64;
            if let Some(&last) = indices.last()
                && idx <= last
            {
                return Err(Error::parse(
                    path,
                    line_no,
                    format!("frame index {idx} does not increase (after {last})"),
                ));
            }
            indices.push(idx);
            &vals[1..]
        } else {
            &vals
        };
        let mut a = [0.0; 12];
        a.copy_from_slice(row);
        poses.push(Se3::from_kitti_row(&a));
        lines.push(line_no);
    }
    if poses.is_empty() {
        return Err(Error::Empty { path: path.to_owned() });
    }
    Ok(KittiPoses {
        poses,
        indices: indexed.unwrap_or(false).then_some(indices),
        lines,
    })
}

/// One KITTI row (no newline).
pub fn format_kitti_row(pose: &Se3) -> String {
    let row = pose.to_kitti_row();
    let parts: Vec<String> = row.iter().map(|v| fmt_f64(*v)).collect();
    parts.join(" ")
}

pub fn write_kitti(path: &Path, poses: &[Se3]) -> Result<()> {
    let mut out = String::with_capacity(poses.len() * 160);
    for p in poses {
        out.push_str(&format_kitti_row(p));
        out.push('\n');
    }
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(out.as_bytes()).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_ROWS: &str = "1.000000e+00 1.197625e-11 1.704638e-10 0.000000e+00 1.197625e-11 1.000000e+00 3.562503e-10 -1.110223e-16 1.704638e-10 3.562503e-10 1.000000e+00 2.220446e-16\n\
9.999995e-01 7.196824e-04 -6.870876e-04 -1.401751e-02 -7.197717e-04 9.999997e-01 -1.295633e-04 -2.820321e-02 6.869946e-04 1.300585e-04 9.999998e-01 1.198998e+00\n";

    #[test]
    fn round_trip_is_exact() {
        let p = Path::new("gt.txt");
        let a = parse_kitti(p, TWO_ROWS).unwrap();
        assert_eq!(a.poses.len(), 2);
        assert_eq!(a.poses[1].t[2], 1.198998);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("out.txt");
        write_kitti(&f, &a.poses).unwrap();
        let b = read_kitti(&f).unwrap();
        assert_eq!(a.poses, b.poses);
        // A second write is byte-identical: the printed digits are stable.
        let f2 = dir.path().join("out2.txt");
        write_kitti(&f2, &b.poses).unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), std::fs::read(&f2).unwrap());
    }

    #[test]
    fn indexed_rows() {
        let text: String = TWO_ROWS
            .lines()
            .enumerate()
            .map(|(i, l)| format!("{} {l}\n", i * 5))
            .collect();
        let a = parse_kitti(Path::new("x"), &text).unwrap();
        assert_eq!(a.indices, Some(vec![0, 5]));
        assert_eq!(a.poses, parse_kitti(Path::new("x"), TWO_ROWS).unwrap().poses);
    }

    #[test]
    fn bad_rows_name_file_and_line() {
        let p = Path::new("est.txt");
        let eleven = "1 0 0 0 0 1 0 0 0 0 1\n";
        let e = parse_kitti(p, &format!("{}{eleven}", TWO_ROWS))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("est.txt:3:") && e.contains("found 11"), "{e}");
        let nan = "1 0 0 0 0 1 0 NaN 0 0 1 0\n";
        let e = parse_kitti(p, nan).unwrap_err().to_string();
        assert!(e.starts_with("est.txt:1:") && e.contains("not finite"), "{e}");
        let e = parse_kitti(p, "\n\n").unwrap_err();
        assert!(matches!(e, Error::Empty { .. }), "{e}");
    }
}
