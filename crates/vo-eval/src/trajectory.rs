//! Trajectory files and how two of them are put in correspondence.
//!
//! KITTI: row k of the estimate is frame k of the ground truth; with a leading frame index the
//! estimate may cover a subset of frames. TUM: timestamps associated as evo does (nearest stamp
//! within `max_diff`, searching from the trajectory with fewer poses).

use crate::{Error, Result};
use std::path::{Path, PathBuf};
use vo_io::Se3;
use vo_io::poses::{PoseFormat, read_kitti, read_tum};

#[derive(Clone, Debug)]
pub struct Trajectory {
    pub path: PathBuf,
    pub poses: Vec<Se3>,
    pub stamps: Option<Vec<f64>>,
    /// Frame index of each pose (KITTI files with 13 values a row).
    pub indices: Option<Vec<u64>>,
    /// Source line of each pose.
    pub lines: Vec<usize>,
}

/// Largest |R Rᵀ − I| entry accepted: files print rotations to 6-9 digits, so theirs are
/// orthonormal to ≈ 1e-6; a block off by more is not a rotation (a bug, or the wrong file).
const ORTHONORMAL: f64 = 1e-3;

/// Why `r` is not a rotation, if it is not.
fn not_a_rotation(r: &vo_io::geometry::Mat3) -> Option<String> {
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
            worst = worst.max((dot - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if worst > ORTHONORMAL || det <= 0.0 {
        Some(format!(
            "its rotation block is not a rotation (max |R Rᵀ - I| = {worst:.2e}, det {det:.3})"
        ))
    } else {
        None
    }
}

impl Trajectory {
    pub fn load(path: &Path, format: PoseFormat) -> Result<Self> {
        let t = Self::read(path, format)?;
        for (i, p) in t.poses.iter().enumerate() {
            if let Some(why) = not_a_rotation(&p.r) {
                let line = t.lines.get(i).copied().unwrap_or(i + 1);
                return Err(vo_io::Error::parse(path, line, format!("pose {i}: {why}")).into());
            }
        }
        Ok(t)
    }

    fn read(path: &Path, format: PoseFormat) -> Result<Self> {
        match format {
            PoseFormat::Kitti => {
                let k = read_kitti(path)?;
                Ok(Self {
                    path: path.to_owned(),
                    poses: k.poses,
                    stamps: None,
                    indices: k.indices,
                    lines: k.lines,
                })
            }
            PoseFormat::Tum => {
                let rows = read_tum(path)?;
                Ok(Self {
                    path: path.to_owned(),
                    poses: rows.iter().map(|r| r.to_se3()).collect(),
                    stamps: Some(rows.iter().map(|r| r.stamp).collect()),
                    indices: None,
                    lines: Vec::new(),
                })
            }
        }
    }

    /// Pose count and the frame each one belongs to.
    fn frame_of(&self, i: usize) -> u64 {
        self.indices.as_ref().map_or(i as u64, |ix| ix[i])
    }
}

/// Corresponding poses of two trajectories, same length, same order.
#[derive(Clone, Debug)]
pub struct Pairing {
    pub gt: Vec<Se3>,
    pub est: Vec<Se3>,
    /// Frame index (KITTI) or reference timestamp (TUM) of each pair.
    pub keys: Vec<f64>,
}

/// KITTI pairing: row for row, or by frame index when either file carries one.
pub fn pair_kitti(gt: &Trajectory, est: &Trajectory) -> Result<Pairing> {
    if gt.indices.is_none() && est.indices.is_none() {
        if gt.poses.len() != est.poses.len() {
            return Err(Error::CountMismatch {
                gt_path: gt.path.clone(),
                gt: gt.poses.len(),
                est_path: est.path.clone(),
                est: est.poses.len(),
            });
        }
        return Ok(Pairing {
            gt: gt.poses.clone(),
            est: est.poses.clone(),
            keys: (0..gt.poses.len()).map(|i| i as f64).collect(),
        });
    }
    let gt_by_frame: std::collections::HashMap<u64, usize> = (0..gt.poses.len()).map(|i| (gt.frame_of(i), i)).collect();
    let mut out = Pairing {
        gt: Vec::new(),
        est: Vec::new(),
        keys: Vec::new(),
    };
    for (i, p) in est.poses.iter().enumerate() {
        let frame = est.frame_of(i);
        let &g = gt_by_frame.get(&frame).ok_or_else(|| Error::UnknownIndex {
            est_path: est.path.clone(),
            line: est.lines.get(i).copied().unwrap_or(i + 1),
            index: frame,
            gt_path: gt.path.clone(),
        })?;
        out.gt.push(gt.poses[g]);
        out.est.push(*p);
        out.keys.push(frame as f64);
    }
    Ok(out)
}

/// evo's `matching_time_indices` for sorted stamps: for each stamp of `a`, the nearest stamp
/// of `b` (ties to the earlier one) if within `max_diff`.
pub fn matching_time_indices(a: &[f64], b: &[f64], max_diff: f64, offset_b: f64) -> (Vec<usize>, Vec<usize>) {
    let b: Vec<f64> = b.iter().map(|s| s + offset_b).collect();
    let (mut ia, mut ib) = (Vec::new(), Vec::new());
    if b.is_empty() {
        return (ia, ib);
    }
    for (i, &s) in a.iter().enumerate() {
        if s < b[0] - max_diff || s > b[b.len() - 1] + max_diff {
            continue;
        }
        let mut j = b.partition_point(|&x| x <= s);
        if j >= b.len() {
            j = b.len() - 1;
        }
        let diff_ub = b[j] - s;
        let diff_lb = if j > 0 { s - b[j - 1] } else { f64::INFINITY };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            j
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            j - 1
        } else {
            continue;
        };
        ia.push(i);
        ib.push(best);
    }
    (ia, ib)
}

/// TUM association as `evo.core.sync.associate_trajectories` (no interpolation).
pub fn associate(gt: &Trajectory, est: &Trajectory, max_diff: f64, offset_est: f64) -> Result<Pairing> {
    let (Some(sg), Some(se)) = (&gt.stamps, &est.stamps) else {
        return Err(Error::Invalid("timestamp association needs TUM files".into()));
    };
    let est_longer = se.len() > sg.len();
    let (short, long, offset) = if est_longer {
        (sg, se, offset_est)
    } else {
        (se, sg, -offset_est)
    };
    let (is, il) = matching_time_indices(short, long, max_diff, offset);
    if is.is_empty() {
        return Err(Error::NoAssociation {
            a: gt.path.clone(),
            b: est.path.clone(),
            max_diff,
        });
    }
    let (ig, ie) = if est_longer { (is, il) } else { (il, is) };
    Ok(Pairing {
        gt: ig.iter().map(|&i| gt.poses[i]).collect(),
        est: ie.iter().map(|&i| est.poses[i]).collect(),
        keys: ig.iter().map(|&i| sg[i]).collect(),
    })
}

/// Loads both files and pairs them by the rules of their format.
pub fn load_pair(gt: &Path, est: &Path, format: PoseFormat, max_diff: f64) -> Result<Pairing> {
    let g = Trajectory::load(gt, format)?;
    let e = Trajectory::load(est, format)?;
    match format {
        PoseFormat::Kitti => pair_kitti(&g, &e),
        PoseFormat::Tum => associate(&g, &e, max_diff, 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_follows_evo() {
        let a = [0.0, 1.0, 2.0, 3.0];
        let b = [0.004, 0.995, 1.006, 2.5, 3.011];
        let (ia, ib) = matching_time_indices(&a, &b, 0.01, 0.0);
        assert_eq!(ia, vec![0, 1]);
        assert_eq!(ib, vec![0, 1]);
        let (ia, ib) = matching_time_indices(&a, &b, 0.02, 0.0);
        assert_eq!((ia, ib), (vec![0, 1, 3], vec![0, 1, 4]));
    }

    fn traj(n: usize, indices: Option<Vec<u64>>) -> Trajectory {
        Trajectory {
            path: PathBuf::from(format!("t{n}.txt")),
            poses: (0..n)
                .map(|i| Se3::new(vo_io::geometry::mat3::IDENTITY, [i as f64, 0.0, 0.0]))
                .collect(),
            stamps: None,
            lines: (1..=n).collect(),
            indices,
        }
    }

    #[test]
    fn kitti_counts_and_indices() {
        let e = pair_kitti(&traj(5, None), &traj(4, None)).unwrap_err().to_string();
        assert!(e.contains("t5.txt has 5 poses") && e.contains("t4.txt has 4"), "{e}");
        let p = pair_kitti(&traj(5, None), &traj(2, Some(vec![1, 3]))).unwrap();
        assert_eq!(p.gt[1].t[0], 3.0);
        let e = pair_kitti(&traj(5, None), &traj(2, Some(vec![1, 7])))
            .unwrap_err()
            .to_string();
        assert!(e.contains("t2.txt:2: frame index 7"), "{e}");
    }
}
