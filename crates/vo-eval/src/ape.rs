//! Absolute pose error, translation part, as `evo_ape` computes it: after the chosen alignment,
//! the distance between corresponding positions.

use crate::align::{Alignment, Similarity, align};
use crate::{ErrorStats, Result};
use vo_io::Se3;

#[derive(Clone, Debug, serde::Serialize)]
pub struct Ape {
    pub stats: ErrorStats,
    #[serde(skip)]
    pub errors: Vec<f64>,
    pub alignment: Alignment,
    pub transform: Similarity,
}

pub fn ape(gt: &[Se3], est: &[Se3], mode: Alignment) -> Result<Ape> {
    let (aligned, transform) = align(gt, est, mode)?;
    let errors: Vec<f64> = gt
        .iter()
        .zip(&aligned)
        .map(|(g, e)| {
            let d = [e.t[0] - g.t[0], e.t[1] - g.t[1], e.t[2] - g.t[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .collect();
    let stats = ErrorStats::of(&errors).ok_or_else(|| crate::Error::Invalid("no poses to compare".into()))?;
    Ok(Ape {
        stats,
        errors,
        alignment: mode,
        transform,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::matrix_from_euler;

    #[test]
    fn identical_is_zero_and_sim3_undoes_a_similarity() {
        let gt: Vec<Se3> = (0..30)
            .map(|i| {
                let f = i as f64;
                Se3::new(matrix_from_euler([0.0, 0.05 * f, 0.0]), [f.sin() * 3.0, 0.01 * f, f])
            })
            .collect();
        assert_eq!(ape(&gt, &gt, Alignment::None).unwrap().stats.max, 0.0);
        let sim = Similarity {
            r: matrix_from_euler([0.1, 0.2, 0.3]),
            t: [1.0, 2.0, 3.0],
            s: 2.5,
        };
        let est: Vec<Se3> = gt.iter().map(|p| sim.apply(p)).collect();
        assert!(ape(&gt, &est, Alignment::None).unwrap().stats.rmse > 1.0);
        assert!(ape(&gt, &est, Alignment::Sim3).unwrap().stats.max < 1e-12);
        assert!(ape(&gt, &est, Alignment::Se3).unwrap().stats.rmse > 1e-3);
    }
}
