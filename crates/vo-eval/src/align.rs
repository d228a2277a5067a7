//! Umeyama alignment of estimated positions to the reference, as evo applies it.

use crate::svd3::svd3;
use crate::{Error, Result};
use vo_io::Se3;
use vo_io::geometry::mat3::{self, Mat3};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    #[default]
    None,
    /// Sim(3) Umeyama scale only, applied about the origin (evo's `--correct_scale` alone).
    Scale,
    Se3,
    Sim3,
}

impl std::str::FromStr for Alignment {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Ok(Self::None),
            "scale" => Ok(Self::Scale),
            "se3" => Ok(Self::Se3),
            "sim3" => Ok(Self::Sim3),
            o => Err(format!("unknown alignment {o:?} (none, scale, se3, sim3)")),
        }
    }
}

impl std::fmt::Display for Alignment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::None => "none",
            Self::Scale => "scale",
            Self::Se3 => "se3",
            Self::Sim3 => "sim3",
        })
    }
}

/// `y ≈ s · R · x + t`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Similarity {
    pub r: Mat3,
    pub t: [f64; 3],
    pub s: f64,
}

impl Similarity {
    pub const IDENTITY: Similarity = Similarity {
        r: mat3::IDENTITY,
        t: [0.0; 3],
        s: 1.0,
    };

    /// Applies to a pose as evo does: scale the position, then left-multiply by `[R | t]`.
    pub fn apply(&self, p: &Se3) -> Se3 {
        let scaled = Se3::new(p.r, [p.t[0] * self.s, p.t[1] * self.s, p.t[2] * self.s]);
        Se3::new(self.r, self.t).compose(&scaled)
    }
}

/// Umeyama (1991) least squares: the similarity mapping points `x` onto `y`.
pub fn umeyama(x: &[[f64; 3]], y: &[[f64; 3]], with_scale: bool) -> Result<Similarity> {
    if x.len() != y.len() || x.is_empty() {
        return Err(Error::Invalid(format!(
            "cannot align {} points to {}",
            x.len(),
            y.len()
        )));
    }
    let n = x.len() as f64;
    let mean = |p: &[[f64; 3]]| {
        let mut m = [0.0; 3];
        for q in p {
            for k in 0..3 {
                m[k] += q[k];
            }
        }
        m.map(|v| v / n)
    };
    let (mx, my) = (mean(x), mean(y));
    let mut sigma_x = 0.0;
    let mut cov = [[0.0; 3]; 3];
    for (a, b) in x.iter().zip(y) {
        let dx = [a[0] - mx[0], a[1] - mx[1], a[2] - mx[2]];
        let dy = [b[0] - my[0], b[1] - my[1], b[2] - my[2]];
        sigma_x += dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += dy[i] * dx[j];
            }
        }
    }
    sigma_x /= n;
    for row in &mut cov {
        for v in row.iter_mut() {
            *v /= n;
        }
    }
    let (u, d, v) = svd3(&cov);
    if d.iter().filter(|s| **s > f64::EPSILON).count() < 2 {
        return Err(Error::Degenerate(
            "positions are (nearly) collinear; rotation about their line is undetermined".into(),
        ));
    }
    let mut sdiag = [1.0, 1.0, 1.0];
    if mat3::det(&u) * mat3::det(&v) < 0.0 {
        sdiag[2] = -1.0;
    }
    let us = [
        [u[0][0] * sdiag[0], u[0][1] * sdiag[1], u[0][2] * sdiag[2]],
        [u[1][0] * sdiag[0], u[1][1] * sdiag[1], u[1][2] * sdiag[2]],
        [u[2][0] * sdiag[0], u[2][1] * sdiag[1], u[2][2] * sdiag[2]],
    ];
    let r = mat3::mul(&us, &mat3::transpose(&v));
    let s = if with_scale {
        (d[0] * sdiag[0] + d[1] * sdiag[1] + d[2] * sdiag[2]) / sigma_x
    } else {
        1.0
    };
    let rmx = mat3::mul_vec(&r, &mx);
    let t = [my[0] - s * rmx[0], my[1] - s * rmx[1], my[2] - s * rmx[2]];
    Ok(Similarity { r, t, s })
}

/// The transform that aligns `est` to `gt` for `mode` (positions only, all poses).
pub fn fit(gt: &[Se3], est: &[Se3], mode: Alignment) -> Result<Similarity> {
    let xs: Vec<[f64; 3]> = est.iter().map(|p| p.t).collect();
    let ys: Vec<[f64; 3]> = gt.iter().map(|p| p.t).collect();
    Ok(match mode {
        Alignment::None => Similarity::IDENTITY,
        Alignment::Se3 => umeyama(&xs, &ys, false)?,
        Alignment::Sim3 => umeyama(&xs, &ys, true)?,
        Alignment::Scale => Similarity {
            s: umeyama(&xs, &ys, true)?.s,
            ..Similarity::IDENTITY
        },
    })
}

/// `est` aligned to `gt`.
pub fn align(gt: &[Se3], est: &[Se3], mode: Alignment) -> Result<(Vec<Se3>, Similarity)> {
    let sim = fit(gt, est, mode)?;
    Ok((est.iter().map(|p| sim.apply(p)).collect(), sim))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::matrix_from_euler;

    #[test]
    fn recovers_a_known_sim3_exactly() {
        let truth = Similarity {
            r: matrix_from_euler([0.3, -1.1, 2.0]),
            t: [4.0, -2.0, 10.0],
            s: 0.37,
        };
        let x: Vec<[f64; 3]> = (0..50)
            .map(|i| {
                let f = i as f64;
                [f.sin() * 10.0, 0.1 * f, (0.3 * f).cos() * 5.0 + f]
            })
            .collect();
        let y: Vec<[f64; 3]> = x
            .iter()
            .map(|p| {
                let q = mat3::mul_vec(&truth.r, p);
                [
                    truth.s * q[0] + truth.t[0],
                    truth.s * q[1] + truth.t[1],
                    truth.s * q[2] + truth.t[2],
                ]
            })
            .collect();
        let got = umeyama(&x, &y, true).unwrap();
        assert!((got.s - truth.s).abs() < 1e-13, "{}", got.s);
        assert!(mat3::max_abs_diff(&got.r, &truth.r) < 1e-13);
        assert!(got.t.iter().zip(truth.t).all(|(a, b)| (a - b).abs() < 1e-12));
        // Without scale the rotation is still exact when the true scale is 1.
        let y1: Vec<[f64; 3]> = x
            .iter()
            .map(|p| {
                let q = mat3::mul_vec(&truth.r, p);
                [q[0] + 1.0, q[1], q[2] - 3.0]
            })
            .collect();
        let se3 = umeyama(&x, &y1, false).unwrap();
        assert!(mat3::max_abs_diff(&se3.r, &truth.r) < 1e-13 && se3.s == 1.0);
    }

    #[test]
    fn planar_points_align_and_a_line_is_degenerate() {
        let x: Vec<[f64; 3]> = (0..20).map(|i| [i as f64, 0.0, (i * i) as f64 * 0.1]).collect();
        let r = matrix_from_euler([0.0, 0.7, 0.0]);
        let y: Vec<[f64; 3]> = x.iter().map(|p| mat3::mul_vec(&r, p)).collect();
        let got = umeyama(&x, &y, false).unwrap();
        assert!(mat3::max_abs_diff(&got.r, &r) < 1e-12);
        let line: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 0.0, 0.0]).collect();
        assert!(matches!(umeyama(&line, &line, true), Err(Error::Degenerate(_))));
    }
}
