//! How far an estimate is from the ground truth in the terms a short real clip allows: the
//! distance travelled, APE without alignment and after Sim(3), beside two estimates that know
//! nothing of the images (standing still; straight ahead at the true mean speed).

use crate::Result;
use crate::align::Alignment;
use crate::ape::ape;
use vo_io::Se3;

/// One row of the table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Row {
    pub name: String,
    pub distance_m: f64,
    pub ape_m: f64,
    /// `None` where Sim(3) is undefined (every position the same).
    pub ape_sim3_m: Option<f64>,
}

/// The length of the path through the poses' positions.
pub fn distance(poses: &[Se3]) -> f64 {
    poses
        .windows(2)
        .map(|w| (0..3).map(|i| (w[1].t[i] - w[0].t[i]).powi(2)).sum::<f64>().sqrt())
        .sum()
}

/// The camera standing at its first pose.
pub fn standing_still(n: usize) -> Vec<Se3> {
    vec![Se3::IDENTITY; n]
}

/// Straight along the camera's optical axis (+z), `step` metres a frame.
pub fn straight_ahead(n: usize, step: f64) -> Vec<Se3> {
    (0..n)
        .map(|k| Se3::new(Se3::IDENTITY.r, [0.0, 0.0, k as f64 * step]))
        .collect()
}

/// The row of `est` against `gt` (both first-pose-at-origin, the same length).
pub fn row(name: &str, gt: &[Se3], est: &[Se3]) -> Result<Row> {
    Ok(Row {
        name: name.into(),
        distance_m: distance(est),
        ape_m: ape(gt, est, Alignment::None)?.stats.rmse,
        ape_sim3_m: ape(gt, est, Alignment::Sim3)
            .ok()
            .map(|a| a.stats.rmse)
            .filter(|v| v.is_finite()),
    })
}

/// The ground truth's own row, then each estimate's, then the two baselines.
pub fn table(gt: &[Se3], estimates: &[(String, Vec<Se3>)]) -> Result<Vec<Row>> {
    let n = gt.len();
    let mut rows = vec![row("ground truth", gt, gt)?];
    for (name, est) in estimates {
        rows.push(row(name, gt, est)?);
    }
    rows.push(row("standing still", gt, &standing_still(n))?);
    let step = distance(gt) / (n.max(2) - 1) as f64;
    rows.push(row(
        "straight ahead at the true mean speed",
        gt,
        &straight_ahead(n, step),
    )?);
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quarter circle of radius 20 m, 21 poses, scaled by `s`.
    fn arc(s: f64) -> Vec<Se3> {
        (0..21)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_2 / 20.0;
                Se3::new(Se3::IDENTITY.r, [s * 20.0 * (1.0 - a.cos()), 0.0, s * 20.0 * a.sin()])
            })
            .collect()
    }

    #[test]
    fn baselines_of_a_drive() {
        let gt = arc(1.0);
        let rows = table(&gt, &[("half scale".into(), arc(0.5))]).unwrap();
        let len = distance(&gt);
        assert!((len - 31.4).abs() < 0.1, "{len}");
        assert!(rows[0].ape_m < 1e-12 && (rows[0].distance_m - len).abs() < 1e-12);
        assert!((rows[1].distance_m - len / 2.0).abs() < 1e-9);
        // Sim(3) recovers the scale; unaligned, half the drive is missing.
        assert!(rows[1].ape_sim3_m.unwrap() < 1e-6 && rows[1].ape_m > 4.0);
        assert_eq!(rows[2].name, "standing still");
        assert_eq!(rows[2].distance_m, 0.0);
        assert!(rows[2].ape_sim3_m.is_none(), "one position: Sim(3) is undefined");
        let straight = &rows[3];
        assert!((straight.distance_m - len).abs() < 1e-9 && straight.ape_m > 1.0);
        assert!(straight_ahead(3, 2.0)[2].t == [0.0, 0.0, 4.0]);
    }
}
