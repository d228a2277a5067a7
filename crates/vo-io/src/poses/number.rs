//! Number formatting and per-line float parsing shared by the text formats.

use crate::{Error, Result};
use std::path::Path;

/// Shortest decimal that parses back to exactly `v`; scientific only for very small or large.
pub fn fmt_f64(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Whole file as text; a missing file or invalid UTF-8 is an error naming the file.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let line = 1 + e.as_bytes()[..e.utf8_error().valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        Error::parse(path, line, "not UTF-8 text")
    })
}

/// Parses the whitespace-separated floats of one line; non-finite values are errors.
pub fn parse_floats(path: &Path, line_no: usize, line: &str) -> Result<Vec<f64>> {
    line.split_whitespace()
        .enumerate()
        .map(|(i, tok)| {
            let v: f64 = tok
                .parse()
                .map_err(|_| Error::parse(path, line_no, format!("value {} is not a number: {tok:?}", i + 1)))?;
            if !v.is_finite() {
                return Err(Error::parse(
                    path,
                    line_no,
                    format!("value {} is not finite: {tok}", i + 1),
                ));
            }
            Ok(v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortest_round_trip() {
        for v in [
            0.0,
            1.0,
            -1.401751e-2,
            1.197625e-11,
            1311868164.363181,
            6.965334221212915e-1,
            -0.0,
            1e300,
        ] {
            let s = fmt_f64(v);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
        }
        assert_eq!(fmt_f64(1.0), "1");
        assert_eq!(fmt_f64(1.197625e-11), "1.197625e-11");
    }

    #[test]
    fn nan_and_garbage_name_the_line() {
        let p = Path::new("x.txt");
        let e = parse_floats(p, 3, "1 2 nan").unwrap_err().to_string();
        assert!(e.contains("x.txt:3") && e.contains("not finite"), "{e}");
        let e = parse_floats(p, 4, "1 abc").unwrap_err().to_string();
        assert!(e.contains("x.txt:4") && e.contains("abc"), "{e}");
    }
}
