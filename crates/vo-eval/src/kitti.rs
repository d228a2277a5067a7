//! The KITTI odometry metric with the semantics of the devkit's `evaluate_odometry.cpp`.
//!
//! Segments of 100, 200, ..., 800 m measured along the ground truth; a first frame every 10
//! frames; the last frame is the first whose GT distance exceeds first + length;
//! `E = inv(inv(P_first)·P_last) · (inv(G_first)·G_last)`; `r = acos(clamp((tr R - 1)/2))`,
//! `t = |t_E|`, both divided by the length. Like the devkit, distances along the path are
//! accumulated in f32 (this decides which frame ends a segment) and inverses are general
//! matrix inverses.
//!
//! Two arithmetics ([`Arithmetic`]): `Devkit` (the default) repeats the devkit's operations
//! ([`crate::devkit`]): errors, lengths, speeds and their sums in f32 and the angle from `acosf`
//! of a float trace, so the numbers equal the devkit's, digit for digit, as published tables
//! were made. Its angle is coarse near zero (a float trace resolves ≈ 3.5e-4 rad), which is
//! why `Precise` exists: f64 throughout and the angle as `atan2(|vee(R - Rᵀ)| / 2, (tr R - 1) / 2)`,
//! exact near zero (identical trajectories give 0).

use crate::{Error, Result};
use std::path::Path;
use vo_io::Se3;

pub const LENGTHS: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];
pub const STEP: usize = 10;
/// The devkit's frame interval for speeds (KITTI records at 10 Hz).
pub const FRAME_DT: f64 = 0.1;

/// How the segment errors are computed (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Arithmetic {
    /// The devkit's: f32 errors and sums, `acosf`.
    #[default]
    Devkit,
    /// f64 throughout, the angle accurate near zero.
    Precise,
}

/// One segment's error: radians per metre and metres per metre.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SegmentError {
    pub first: usize,
    pub len: f64,
    pub r_err: f64,
    pub t_err: f64,
    /// Metres per second over the segment.
    pub speed: f64,
}

/// Mean errors of a group of segments, in the units papers print.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ErrorBin {
    /// Segment length (m) or driving speed (m/s) of the bin's centre.
    pub at: f64,
    pub t_rel_pct: f64,
    pub r_rel_deg_per_100m: f64,
    pub segments: usize,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct KittiResult {
    pub t_rel_pct: f64,
    pub r_rel_deg_per_100m: f64,
    pub segments: usize,
    pub path_length_m: f64,
    pub frames: usize,
    pub by_length: Vec<ErrorBin>,
    pub by_speed: Vec<ErrorBin>,
    pub arithmetic: Arithmetic,
    #[serde(skip)]
    pub errors: Vec<SegmentError>,
}

/// The devkit's `trajectoryDistances`, in f32 as there.
pub fn trajectory_distances(poses: &[Se3]) -> Vec<f32> {
    let mut dist = Vec::with_capacity(poses.len());
    if poses.is_empty() {
        return dist;
    }
    dist.push(0.0f32);
    for w in poses.windows(2) {
        let (a, b) = (&w[0].t, &w[1].t);
        let (dx, dy, dz) = ((b[0] - a[0]) as f32, (b[1] - a[1]) as f32, (b[2] - a[2]) as f32);
        let last = *dist.last().expect("non-empty");
        dist.push(last + (dx * dx + dy * dy + dz * dz).sqrt());
    }
    dist
}

fn last_frame(dist: &[f32], first: usize, len: f64) -> Option<usize> {
    let target = dist[first] + len as f32;
    (first..dist.len()).find(|&i| dist[i] > target)
}

/// The devkit's `calcSequenceErrors`.
pub fn sequence_errors(gt: &[Se3], est: &[Se3], arith: Arithmetic) -> Vec<SegmentError> {
    let dist = trajectory_distances(gt);
    let mut out = Vec::new();
    for first in (0..gt.len()).step_by(STEP) {
        for &len in &LENGTHS {
            let Some(last) = last_frame(&dist, first, len) else {
                continue;
            };
            let e = match arith {
                Arithmetic::Devkit => devkit_segment(gt, est, first, last, len),
                Arithmetic::Precise => Some(precise_segment(gt, est, first, last, len)),
            };
            out.extend(e);
        }
    }
    out
}

fn precise_segment(gt: &[Se3], est: &[Se3], first: usize, last: usize, len: f64) -> SegmentError {
    let delta_gt = gt[first].affine_inverse().compose(&gt[last]);
    let delta_est = est[first].affine_inverse().compose(&est[last]);
    let err = delta_est.affine_inverse().compose(&delta_gt);
    let frames = (last - first + 1) as f64;
    SegmentError {
        first,
        len,
        r_err: rotation_angle(&err.r) / len,
        t_err: err.translation_norm() / len,
        speed: len / (FRAME_DT * frames),
    }
}

/// A segment as the devkit computes it (`None` where a pose is singular, which it skips).
fn devkit_segment(gt: &[Se3], est: &[Se3], first: usize, last: usize, len: f64) -> Option<SegmentError> {
    let e = crate::devkit::segment_error((&gt[first], &gt[last]), (&est[first], &est[last]))?;
    let len32 = len as f32;
    let frames = (last - first + 1) as f32;
    Some(SegmentError {
        first,
        len,
        r_err: (crate::devkit::rotation_error(&e) / len32) as f64,
        t_err: (crate::devkit::translation_error(&e) / len32) as f64,
        speed: (len32 as f64 / (FRAME_DT * frames as f64)) as f32 as f64,
    })
}

/// Rotation angle in [0, π], accurate at small angles.
pub fn rotation_angle(r: &vo_io::geometry::Mat3) -> f64 {
    let (x, y, z) = (r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]);
    let s = 0.5 * (x * x + y * y + z * z).sqrt();
    let c = 0.5 * (r[0][0] + r[1][1] + r[2][2] - 1.0);
    s.atan2(c)
}

/// Mean errors (m/m, rad/m) of `errors`, summed as the arithmetic sums them (the devkit: in
/// f32, in order); `None` without segments.
fn means(errors: &[&SegmentError], arith: Arithmetic) -> Option<(f64, f64)> {
    if errors.is_empty() {
        return None;
    }
    Some(match arith {
        Arithmetic::Devkit => {
            let (mut t, mut r) = (0.0f32, 0.0f32);
            for e in errors {
                t += e.t_err as f32;
                r += e.r_err as f32;
            }
            let n = errors.len() as f32;
            ((t / n) as f64, (r / n) as f64)
        }
        Arithmetic::Precise => {
            let n = errors.len() as f64;
            (
                errors.iter().map(|e| e.t_err).sum::<f64>() / n,
                errors.iter().map(|e| e.r_err).sum::<f64>() / n,
            )
        }
    })
}

/// Mean over segments in % and °/100 m; `None` without segments.
pub fn mean_errors(errors: &[SegmentError], arith: Arithmetic) -> Option<(f64, f64)> {
    let all: Vec<&SegmentError> = errors.iter().collect();
    let (t, r) = means(&all, arith)?;
    Some((100.0 * t, r.to_degrees() * 100.0))
}

fn bin(errors: &[SegmentError], arith: Arithmetic, at: f64, pick: impl Fn(&SegmentError) -> bool) -> Option<ErrorBin> {
    let sel: Vec<&SegmentError> = errors.iter().filter(|e| pick(e)).collect();
    // The devkit needs at least 3 segments for a point.
    if sel.len() < 3 {
        return None;
    }
    let (t, r) = means(&sel, arith)?;
    Some(ErrorBin {
        at,
        t_rel_pct: 100.0 * t,
        r_rel_deg_per_100m: r.to_degrees() * 100.0,
        segments: sel.len(),
    })
}

/// Error by segment length (Fig. 5a/b) as the devkit's `saveErrorPlots`.
pub fn by_length(errors: &[SegmentError], arith: Arithmetic) -> Vec<ErrorBin> {
    LENGTHS
        .iter()
        .filter_map(|&l| bin(errors, arith, l, |e| (e.len - l).abs() < 1.0))
        .collect()
}

/// Error by speed (Fig. 5c/d): centres 2, 4, ..., 24 m/s, window ± 2 m/s, as the devkit
/// (which subtracts in f32).
pub fn by_speed(errors: &[SegmentError], arith: Arithmetic) -> Vec<ErrorBin> {
    (1..=12)
        .map(|k| 2.0 * k as f64)
        .filter_map(|s| {
            bin(errors, arith, s, |e| match arith {
                Arithmetic::Devkit => (e.speed as f32 - s as f32).abs() < 2.0,
                Arithmetic::Precise => (e.speed - s).abs() < 2.0,
            })
        })
        .collect()
}

/// Evaluates one sequence with the devkit's arithmetic; `gt_path` names the file in the "too
/// short" error.
pub fn evaluate(gt: &[Se3], est: &[Se3], gt_path: &Path) -> Result<KittiResult> {
    evaluate_with(gt, est, gt_path, Arithmetic::Devkit)
}

pub fn evaluate_with(gt: &[Se3], est: &[Se3], gt_path: &Path, arith: Arithmetic) -> Result<KittiResult> {
    if gt.len() != est.len() {
        return Err(Error::Invalid(format!(
            "{} ground-truth poses for {} estimates",
            gt.len(),
            est.len()
        )));
    }
    let errors = sequence_errors(gt, est, arith);
    let path_length_m = trajectory_distances(gt).last().copied().unwrap_or(0.0) as f64;
    let Some((t_rel_pct, r_rel_deg_per_100m)) = mean_errors(&errors, arith) else {
        return Err(Error::NoSegments {
            path: gt_path.to_owned(),
            length: path_length_m,
            shortest: LENGTHS[0],
        });
    };
    Ok(KittiResult {
        t_rel_pct,
        r_rel_deg_per_100m,
        segments: errors.len(),
        path_length_m,
        frames: gt.len(),
        by_length: by_length(&errors, arith),
        by_speed: by_speed(&errors, arith),
        arithmetic: arith,
        errors,
    })
}

/// Several sequences: pooled over all segments (the devkit's `stats.txt`) and the mean of
/// per-sequence values (what papers print, e.g. DeepVO's Table II).
#[derive(Clone, Debug, serde::Serialize)]
pub struct MultiSequence {
    pub pooled_t_rel_pct: f64,
    pub pooled_r_rel_deg_per_100m: f64,
    pub mean_t_rel_pct: f64,
    pub mean_r_rel_deg_per_100m: f64,
    pub segments: usize,
}

pub fn combine(results: &[&KittiResult]) -> Option<MultiSequence> {
    if results.is_empty() {
        return None;
    }
    let all: Vec<SegmentError> = results.iter().flat_map(|r| r.errors.iter().copied()).collect();
    let (pt, pr) = mean_errors(&all, results[0].arithmetic)?;
    let n = results.len() as f64;
    Some(MultiSequence {
        pooled_t_rel_pct: pt,
        pooled_r_rel_deg_per_100m: pr,
        mean_t_rel_pct: results.iter().map(|r| r.t_rel_pct).sum::<f64>() / n,
        mean_r_rel_deg_per_100m: results.iter().map(|r| r.r_rel_deg_per_100m).sum::<f64>() / n,
        segments: all.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::{PoseVector, integrate_vectors};

    /// 1 m steps with a steady left-right weave so that rotations are non-trivial.
    fn drive(n: usize) -> Vec<Se3> {
        let steps: Vec<PoseVector> = (0..n - 1)
            .map(|k| PoseVector([0.001, 0.01 * (k as f64 * 0.05).sin(), 0.0, 0.0, 0.0, 1.0]))
            .collect();
        integrate_vectors(Se3::IDENTITY, &steps)
    }

    fn precise(gt: &[Se3], est: &[Se3]) -> KittiResult {
        evaluate_with(gt, est, Path::new("gt"), Arithmetic::Precise).unwrap()
    }

    #[test]
    fn identical_trajectories_have_zero_error() {
        let gt = drive(1200);
        let r = precise(&gt, &gt);
        assert!(r.segments > 100);
        assert_eq!(r.t_rel_pct, 0.0);
        assert!(r.r_rel_deg_per_100m < 1e-9, "{}", r.r_rel_deg_per_100m);
        // The devkit's f32 arithmetic leaves rounding noise, far below any real error.
        let d = evaluate(&gt, &gt, Path::new("gt")).unwrap();
        assert!(d.t_rel_pct < 1e-9 && d.r_rel_deg_per_100m < 1e-6, "{d:?}");
    }

    #[test]
    fn the_two_arithmetics_agree_to_float_precision_on_real_errors() {
        let gt = drive(1500);
        let est: Vec<Se3> = drive(1500)
            .iter()
            .map(|p| Se3::new(p.r, p.t.map(|v| v * 1.02)))
            .collect();
        let (d, p) = (evaluate(&gt, &est, Path::new("gt")).unwrap(), precise(&gt, &est));
        assert_eq!(d.segments, p.segments);
        assert!(
            (d.t_rel_pct / p.t_rel_pct - 1.0).abs() < 1e-6,
            "{} {}",
            d.t_rel_pct,
            p.t_rel_pct
        );
    }

    #[test]
    fn scaling_translations_by_1_01_is_exactly_one_percent() {
        // Straight GT, 0.1 m per frame. Scaling about the origin scales every relative
        // translation by 1.01, so |t_E| = 0.01 · (chord of the segment); on a straight line the
        // chord is the GT distance from first to last, which exceeds L by under one step.
        let gt = integrate_vectors(Se3::IDENTITY, &vec![PoseVector([0.0, 0.0, 0.0, 0.0, 0.0, 0.1]); 9000]);
        let est: Vec<Se3> = gt.iter().map(|p| Se3::new(p.r, p.t.map(|v| v * 1.01))).collect();
        let r = precise(&gt, &est);
        let dist = trajectory_distances(&gt);
        let expect = 100.0
            * r.errors
                .iter()
                .map(|e| {
                    let last = last_frame(&dist, e.first, e.len).unwrap();
                    0.01 * (gt[last].t[2] - gt[e.first].t[2]) / e.len
                })
                .sum::<f64>()
            / r.errors.len() as f64;
        assert!((r.t_rel_pct - expect).abs() < 1e-9, "{} vs {expect}", r.t_rel_pct);
        assert_eq!(format!("{:.3}", r.t_rel_pct), "1.000");
        assert!(r.r_rel_deg_per_100m < 1e-9, "{}", r.r_rel_deg_per_100m);
        assert!(r.by_length.iter().all(|b| (b.t_rel_pct - 1.0).abs() < 1.1e-3));
    }

    #[test]
    fn constant_yaw_drift_per_metre() {
        // GT: straight line along z, 1 m per frame. Estimate: the same steps with an extra yaw
        // of d rad per metre. Over a segment of L metres the relative estimate rotates by d·L
        // about y: r_err = d·L / L = d, so r_rel = d in °/100 m = d · 180/π · 100.
        let n = 1000;
        let d = 1e-4;
        let gt = integrate_vectors(Se3::IDENTITY, &vec![PoseVector([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]); n - 1]);
        let est = integrate_vectors(Se3::IDENTITY, &vec![PoseVector([0.0, d, 0.0, 0.0, 0.0, 1.0]); n - 1]);
        let r = precise(&gt, &est);
        // Segments end at the first frame beyond L, i.e. after L + 1 steps: r_err = d (L+1)/L.
        let expect: f64 = r.errors.iter().map(|e| d * (e.len + 1.0) / e.len).sum::<f64>() / r.errors.len() as f64;
        assert!((r.r_rel_deg_per_100m - expect.to_degrees() * 100.0).abs() < 1e-9);
        // And to first order that is d itself.
        assert!((r.r_rel_deg_per_100m / (d.to_degrees() * 100.0) - 1.0).abs() < 0.01);
    }

    #[test]
    fn short_ground_truth_has_no_segment() {
        let gt = drive(50);
        let e = evaluate(&gt, &gt, Path::new("short_gt.txt")).unwrap_err().to_string();
        assert!(
            e.contains("short_gt.txt") && e.contains("49.0 m") && e.contains("no segment"),
            "{e}"
        );
    }

    #[test]
    fn speed_bins_follow_the_devkit() {
        let gt = drive(1500);
        let est: Vec<Se3> = gt.iter().map(|p| Se3::new(p.r, p.t.map(|v| v * 1.02))).collect();
        let r = evaluate(&gt, &est, Path::new("gt")).unwrap();
        // 1 m per frame at 10 Hz is ~10 m/s: bins 8, 10 and 12 (window ± 2) hold the segments.
        let at: Vec<f64> = r.by_speed.iter().map(|b| b.at).collect();
        assert!(at.contains(&10.0), "{at:?}");
        assert!(at.iter().all(|s| (8.0..=12.0).contains(s)), "{at:?}");
    }
}
