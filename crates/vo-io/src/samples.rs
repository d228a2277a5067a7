//! Training samples: sequences cut into sub-sequences with relative-pose targets.
//!
//! A sub-sequence of `L` frames gives `L - 1` stacked pairs and `L - 1` targets
//! ([`PoseVector`] of frame k+1 in frame k). The paper segments trajectories into many
//! sub-sequences; DeepVO-pytorch draws `L` in 5..=7 (`SubsequenceSpec::deepvo_pytorch`).

use crate::geometry::{PoseVector, relative_vectors};
use crate::rng::SplitMix64;
use crate::{Error, Result, Se3};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SubsequenceSpec {
    /// Frames per sub-sequence, drawn uniformly in `min_len..=max_len` for each window.
    pub min_len: usize,
    pub max_len: usize,
    /// Frames between the starts of consecutive windows (`stride < len` overlaps).
    pub stride: usize,
}

impl SubsequenceSpec {
    pub fn fixed(len: usize, stride: usize) -> Self {
        Self {
            min_len: len,
            max_len: len,
            stride,
        }
    }

    pub fn deepvo_pytorch() -> Self {
        Self {
            min_len: 5,
            max_len: 7,
            stride: 5,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if self.min_len < 2 || self.max_len < self.min_len || self.stride == 0 {
            return Err(Error::Invalid(format!(
                "sub-sequence spec needs 2 <= min_len <= max_len and stride >= 1, got {self:?}"
            )));
        }
        Ok(())
    }
}

/// A window `start .. start + frames` of sequence `sequence`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Subsequence {
    pub sequence: usize,
    pub start: usize,
    pub frames: usize,
}

/// Cuts sequences of the given frame counts into windows; deterministic for a seed.
/// A tail shorter than `min_len` is dropped, a tail shorter than the drawn length is shortened.
pub fn split(seq_lengths: &[usize], spec: SubsequenceSpec, seed: u64) -> Result<Vec<Subsequence>> {
    spec.validate()?;
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    for (sequence, &n) in seq_lengths.iter().enumerate() {
        let mut start = 0;
        while start + spec.min_len <= n {
            let want = rng.range_usize(spec.min_len, spec.max_len);
            let frames = want.min(n - start);
            out.push(Subsequence {
                sequence,
                start,
                frames,
            });
            start += spec.stride;
        }
    }
    Ok(out)
}

/// Targets of one window given its sequence's absolute poses.
pub fn targets(poses: &[Se3], sub: &Subsequence) -> Vec<PoseVector> {
    relative_vectors(&poses[sub.start..sub.start + sub.frames])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_and_respect_the_spec() {
        let subs = split(&[20, 4, 7], SubsequenceSpec::fixed(5, 3), 0).unwrap();
        let starts: Vec<(usize, usize, usize)> = subs.iter().map(|s| (s.sequence, s.start, s.frames)).collect();
        assert_eq!(
            starts,
            vec![
                (0, 0, 5),
                (0, 3, 5),
                (0, 6, 5),
                (0, 9, 5),
                (0, 12, 5),
                (0, 15, 5),
                (2, 0, 5)
            ]
        );
        let r = split(&[1000], SubsequenceSpec::deepvo_pytorch(), 42).unwrap();
        assert!(
            r.iter()
                .all(|s| (5..=7).contains(&s.frames) && s.start + s.frames <= 1000)
        );
        assert!(r.iter().any(|s| s.frames == 5) && r.iter().any(|s| s.frames == 7));
        assert_eq!(r, split(&[1000], SubsequenceSpec::deepvo_pytorch(), 42).unwrap());
        assert!(split(&[10], SubsequenceSpec::fixed(1, 1), 0).is_err());
    }

    #[test]
    fn targets_are_relative_motions() {
        let poses: Vec<Se3> = (0..6)
            .map(|i| Se3::new(crate::geometry::matrix_from_euler([0.0; 3]), [0.0, 0.0, i as f64]))
            .collect();
        let t = targets(
            &poses,
            &Subsequence {
                sequence: 0,
                start: 1,
                frames: 4,
            },
        );
        assert_eq!(t.len(), 3);
        assert!(t.iter().all(|v| (v.0[5] - 1.0).abs() < 1e-15));
    }
}
