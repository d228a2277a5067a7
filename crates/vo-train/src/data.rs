//! Training data: sequence directories decoded once into memory, cut into sub-sequences.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use vo_io::Se3;
use vo_io::dataset::SequenceDir;
use vo_io::frame::{FrameDecoder, FrameSize, Normalization};
use vo_io::samples::{Subsequence, SubsequenceSpec, split, targets, tracks as cut_tracks};

pub struct Sequence {
    pub dir: PathBuf,
    /// Decoded frames, `p / 255` per channel (normalised later with the training-set mean).
    pub frames: Vec<Vec<f32>>,
    pub poses: Vec<Se3>,
}

/// Decodes every frame of every directory at `size`. A frame that cannot be decoded is an
/// error naming it: training on a silently shortened sequence would corrupt its targets.
pub fn load(dirs: &[PathBuf], size: FrameSize, on_frame: &dyn Fn()) -> Result<Vec<Sequence>> {
    if dirs.is_empty() {
        bail!("no sequence directories given");
    }
    let mut out = Vec::new();
    for d in dirs {
        let seq = SequenceDir::open(d, None)?;
        let poses = seq.require_poses()?.to_vec();
        if seq.len() < 2 {
            bail!("{}: a sequence needs at least 2 frames", d.display());
        }
        let mut dec = FrameDecoder::new(size, Normalization::UNIT);
        let mut frames = Vec::with_capacity(seq.len());
        for p in &seq.images {
            let mut f = vec![0.0f32; size.frame_len()];
            dec.decode_file(p, &mut f)
                .with_context(|| format!("training data {}", d.display()))?;
            frames.push(f);
            on_frame();
        }
        out.push(Sequence {
            dir: d.clone(),
            frames,
            poses,
        });
    }
    Ok(out)
}

/// `s` seen in a mirror: every frame (`3 x h x width`) flipped left to right and the motion
/// reflected through the camera's y-z plane, `P' = M P M` with `M = diag(−1, 1, 1)`, so turns
/// (yaw), roll and sideways moves change sign and the rest stays. Training on both halves
/// leaves a model no reason to prefer one side (the bundled one's heading drifted on a
/// straight real road).
pub fn mirrored(s: &Sequence, width: usize) -> Sequence {
    let flip = |f: &Vec<f32>| -> Vec<f32> {
        let mut g = f.clone();
        g.chunks_exact_mut(width).for_each(|row| row.reverse());
        g
    };
    let m = [-1.0, 1.0, 1.0];
    let reflect = |p: &Se3| Se3 {
        r: std::array::from_fn(|i| std::array::from_fn(|j| m[i] * m[j] * p.r[i][j])),
        t: std::array::from_fn(|i| m[i] * p.t[i]),
    };
    Sequence {
        dir: s.dir.join("mirrored"),
        frames: s.frames.iter().map(flip).collect(),
        poses: s.poses.iter().map(reflect).collect(),
    }
}

/// Per-channel mean and std of `p / 255` over all frames (the paper subtracts the mean RGB).
pub fn channel_stats(seqs: &[Sequence], pixels: usize) -> ([f32; 3], [f32; 3]) {
    let (mut s, mut s2, mut n) = ([0.0f64; 3], [0.0f64; 3], 0.0f64);
    for f in seqs.iter().flat_map(|q| &q.frames) {
        for c in 0..3 {
            for v in &f[c * pixels..(c + 1) * pixels] {
                s[c] += *v as f64;
                s2[c] += (*v as f64) * (*v as f64);
            }
        }
        n += pixels as f64;
    }
    let mean = std::array::from_fn(|c| (s[c] / n) as f32);
    let std = std::array::from_fn(|c| ((s2[c] / n - (s[c] / n).powi(2)).max(1e-6).sqrt()) as f32);
    (mean, std)
}

pub fn normalise(seqs: &mut [Sequence], pixels: usize, mean: [f32; 3], std: [f32; 3]) {
    for f in seqs.iter_mut().flat_map(|q| q.frames.iter_mut()) {
        for c in 0..3 {
            f[c * pixels..(c + 1) * pixels]
                .iter_mut()
                .for_each(|v| *v = (*v - mean[c]) / std[c]);
        }
    }
}

/// One training sample: its frames (by reference) and targets.
pub struct Sample<'a> {
    pub frames: Vec<&'a [f32]>,
    pub targets: Vec<[f32; 6]>,
}

fn sample<'a>(seqs: &'a [Sequence], sub: &Subsequence) -> Sample<'a> {
    let s = &seqs[sub.sequence];
    Sample {
        frames: s.frames[sub.start..sub.start + sub.frames]
            .iter()
            .map(|f| f.as_slice())
            .collect(),
        targets: targets(&s.poses, sub).iter().map(|v| v.to_f32()).collect(),
    }
}

pub fn samples<'a>(seqs: &'a [Sequence], spec: SubsequenceSpec, seed: u64) -> Result<Vec<Sample<'a>>> {
    let lens: Vec<usize> = seqs.iter().map(|s| s.frames.len()).collect();
    let subs: Vec<Subsequence> = split(&lens, spec, seed)?;
    Ok(subs.iter().map(|sub| sample(seqs, sub)).collect())
}

/// Tracks of consecutive windows for stateful training (see `vo_io::samples::tracks`).
pub fn tracks<'a>(seqs: &'a [Sequence], window: usize, track: usize, seed: u64) -> Result<Vec<Vec<Sample<'a>>>> {
    let lens: Vec<usize> = seqs.iter().map(|s| s.frames.len()).collect();
    Ok(cut_tracks(&lens, window, track, seed)?
        .iter()
        .map(|t| t.iter().map(|sub| sample(seqs, sub)).collect())
        .collect())
}

/// Mean training target, the output bias a fresh model starts from (so its first prediction
/// is the mean motion rather than noise).
pub fn mean_target(seqs: &[Sequence]) -> [f32; 6] {
    let mut sum = [0.0f64; 6];
    let mut n = 0.0f64;
    for s in seqs {
        for v in vo_io::geometry::relative_vectors(&s.poses) {
            sum.iter_mut().zip(v.0).for_each(|(a, b)| *a += b);
            n += 1.0;
        }
    }
    sum.map(|x| (x / n.max(1.0)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::{matrix_from_euler, relative_vectors};

    /// A turn to one side, rolling and sliding to that side, in the mirror: yaw, roll and the
    /// sideways move change sign; pitch, height and forward motion stay; the frames flip.
    #[test]
    fn the_mirror_flips_frames_and_the_sideways_motion() {
        let (w, h) = (4, 2);
        let frame: Vec<f32> = (0..3 * h * w).map(|i| i as f32).collect();
        let s = Sequence {
            dir: PathBuf::from("d"),
            frames: vec![frame.clone(), frame],
            poses: vec![
                Se3::IDENTITY,
                Se3 {
                    r: matrix_from_euler([0.02, 0.1, 0.03]),
                    t: [0.3, -0.05, 1.2],
                },
            ],
        };
        let m = mirrored(&s, w);
        assert_eq!(&m.frames[0][..w], &[3.0, 2.0, 1.0, 0.0]);
        assert_eq!(&m.frames[1][5 * w..], &[23.0, 22.0, 21.0, 20.0]);
        let (a, b) = (relative_vectors(&s.poses)[0].0, relative_vectors(&m.poses)[0].0);
        let mut sides = 0;
        for i in 0..6 {
            if (a[i] + b[i]).abs() < 1e-12 && a[i].abs() > 1e-3 {
                sides += 1;
            } else {
                assert!((a[i] - b[i]).abs() < 1e-12, "component {i}: {} vs {}", a[i], b[i]);
            }
        }
        assert_eq!(sides, 3, "yaw, roll and the sideways move change sign: {a:?} vs {b:?}");
        assert_eq!(mirrored(&m, w).frames, s.frames, "twice is the original");
    }
}
