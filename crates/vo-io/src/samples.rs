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

/// Stateful training: each sequence, from a random first frame, is cut into tracks of
/// consecutive windows of `window` frames that share their boundary frame, so a track covers
/// every pair of its stretch exactly once and the LSTM state can be carried from one window to
/// the next, as at inference. A track holds at most `track` frames; a last window shorter than
/// 2 frames is dropped.
pub fn tracks(seq_lengths: &[usize], window: usize, track: usize, seed: u64) -> Result<Vec<Vec<Subsequence>>> {
    if window < 2 || track < window {
        return Err(Error::Invalid(format!(
            "tracks need window >= 2 and track >= window, got window {window}, track {track}"
        )));
    }
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    for (sequence, &n) in seq_lengths.iter().enumerate() {
        if n < 2 {
            continue;
        }
        let mut start = rng.range_usize(0, (window - 2).min(n - 2));
        while start + 1 < n {
            let end = (start + track).min(n);
            let mut t = Vec::new();
            let mut s = start;
            while s + 1 < end {
                let frames = window.min(end - s);
                t.push(Subsequence {
                    sequence,
                    start: s,
                    frames,
                });
                s += frames - 1;
            }
            out.push(t);
            start = end - 1;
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
    fn tracks_chain_windows_over_every_pair_once() {
        let lens = [50, 3, 17];
        for seed in 0..20 {
            let ts = tracks(&lens, 6, 20, seed).unwrap();
            let mut pairs = vec![Vec::new(); lens.len()];
            for t in &ts {
                assert!(t.iter().map(|w| w.frames - 1).sum::<usize>() <= 19);
                for (a, b) in t.iter().zip(t.iter().skip(1)) {
                    assert_eq!(b.start, a.start + a.frames - 1, "windows share their boundary frame");
                }
                for w in t {
                    assert!((2..=6).contains(&w.frames) && w.start + w.frames <= lens[w.sequence]);
                    pairs[w.sequence].extend(w.start..w.start + w.frames - 1);
                }
            }
            for (s, p) in pairs.iter().enumerate() {
                let first = p[0];
                assert!(first <= 4);
                assert_eq!(*p, (first..lens[s] - 1).collect::<Vec<_>>(), "seed {seed} sequence {s}");
            }
        }
        assert!(tracks(&[10], 1, 5, 0).is_err() && tracks(&[10], 6, 5, 0).is_err());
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
