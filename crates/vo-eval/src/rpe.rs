//! Relative pose error as `evo_rpe` computes it (default options: consecutive pairs chosen on
//! the estimate, no alignment): `E = inv(inv(Q_i)·Q_j) · inv(P_i)·P_j` with rigid inverses.

use crate::{Error, ErrorStats, Result};
use vo_io::Se3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DeltaUnit {
    Frames,
    #[serde(rename = "m")]
    Meters,
}

impl std::str::FromStr for DeltaUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "frames" | "f" => Ok(Self::Frames),
            "m" | "meters" | "metres" => Ok(Self::Meters),
            o => Err(format!("unknown delta unit {o:?} (frames or m)")),
        }
    }
}

/// Translation (metres) or rotation angle (degrees) of the relative error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RpePart {
    Translation,
    Rotation,
}

/// evo's `filter_pairs_by_index` / `filter_pairs_by_path` (not all pairs).
pub fn pairs(poses: &[Se3], delta: f64, unit: DeltaUnit) -> Result<Vec<(usize, usize)>> {
    if delta.is_nan() || delta <= 0.0 || !delta.is_finite() {
        return Err(Error::Invalid(format!("RPE delta must be positive, got {delta}")));
    }
    let ids: Vec<usize> = match unit {
        DeltaUnit::Frames => {
            if delta.fract() != 0.0 {
                return Err(Error::Invalid(format!("a delta in frames must be whole, got {delta}")));
            }
            (0..poses.len()).step_by(delta as usize).collect()
        }
        DeltaUnit::Meters => {
            let mut ids = vec![0];
            let mut path = 0.0;
            for i in 1..poses.len() {
                let (a, b) = (&poses[i - 1].t, &poses[i].t);
                path += ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
                if path >= delta {
                    ids.push(i);
                    path = 0.0;
                }
            }
            ids
        }
    };
    Ok(ids.windows(2).map(|w| (w[0], w[1])).collect())
}

/// Rotation angle of the nearest rotation, as scipy's `Rotation.from_matrix(..).as_rotvec()`
/// norm: Markley's quaternion from the largest decision term, normalised.
pub fn rotation_angle(m: &vo_io::geometry::Mat3) -> f64 {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let decision = [m[0][0], m[1][1], m[2][2], tr];
    let choice = (0..4)
        .max_by(|&a, &b| decision[a].partial_cmp(&decision[b]).expect("finite"))
        .expect("4");
    let mut q = [0.0; 4]; // x y z w
    if choice != 3 {
        let i = choice;
        let j = (i + 1) % 3;
        let k = (j + 1) % 3;
        q[i] = 1.0 - tr + 2.0 * m[i][i];
        q[j] = m[j][i] + m[i][j];
        q[k] = m[k][i] + m[i][k];
        q[3] = m[k][j] - m[j][k];
    } else {
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1.0 + tr];
    }
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let v = ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()) / n;
    2.0 * v.atan2((q[3] / n).abs())
}

pub fn rpe(gt: &[Se3], est: &[Se3], delta: f64, unit: DeltaUnit, part: RpePart) -> Result<(ErrorStats, Vec<f64>)> {
    if gt.len() != est.len() {
        return Err(Error::Invalid(format!(
            "RPE needs paired trajectories ({} vs {})",
            gt.len(),
            est.len()
        )));
    }
    let errors: Vec<f64> = pairs(est, delta, unit)?
        .into_iter()
        .map(|(i, j)| {
            let q = gt[i].inverse().compose(&gt[j]);
            let p = est[i].inverse().compose(&est[j]);
            let e = q.inverse().compose(&p);
            match part {
                RpePart::Translation => e.translation_norm(),
                RpePart::Rotation => rotation_angle(&e.r).to_degrees(),
            }
        })
        .collect();
    let stats = ErrorStats::of(&errors).ok_or_else(|| {
        Error::Invalid(format!(
            "no pose pairs {delta} {unit:?} apart: the trajectory is too short"
        ))
    })?;
    Ok((stats, errors))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::matrix_from_euler;

    #[test]
    fn pairs_by_frames_and_by_path() {
        let p: Vec<Se3> = (0..10)
            .map(|i| Se3::new(vo_io::geometry::mat3::IDENTITY, [0.0, 0.0, 0.6 * i as f64]))
            .collect();
        assert_eq!(pairs(&p, 3.0, DeltaUnit::Frames).unwrap(), vec![(0, 3), (3, 6), (6, 9)]);
        // Every 2 frames the path reaches 1.2 >= 1 m.
        assert_eq!(
            pairs(&p, 1.0, DeltaUnit::Meters).unwrap(),
            vec![(0, 2), (2, 4), (4, 6), (6, 8)]
        );
        assert!(pairs(&p, 0.0, DeltaUnit::Frames).is_err());
    }

    #[test]
    fn rotation_angle_is_exact_for_rotations() {
        for a in [0.01, 1.0, 3.0] {
            let r = matrix_from_euler([0.3 * a, -0.5 * a, 0.8 * a]);
            let expect = Se3::new(r, [0.0; 3]).rotation_angle();
            assert!((rotation_angle(&r) - expect).abs() < 1e-7, "{a}");
        }
        // Small angles stay exact where acos of the trace would lose half the digits.
        for a in [1e-9, 1e-5, 0.2, 3.1] {
            let r = matrix_from_euler([0.0, a, 0.0]);
            assert!((rotation_angle(&r) - a).abs() < 1e-15 * a.max(1.0) * 4.0, "{a}");
        }
    }
}
