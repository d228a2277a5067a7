//! A stream of frames: consecutive frames paired for the CNN, the LSTM state carried, poses
//! chained. The pipeline's stages use [`Pairing`] and [`next_pose`] too, so both paths compute
//! the same numbers.

use crate::{Error, Result};
use vo_cnn::{Pair, PairEncoder};
use vo_io::Se3;
use vo_io::geometry::PoseVector;
use vo_lstm::{LstmState, PoseRegressor};

/// A stream's last three good frames, in a ring: the last pair is the two newest where they
/// lie (one copy per frame, none per pair), and the pair before it stays readable until the
/// next push (the CNN stage encodes a held pair beside the next one).
pub struct Pairing {
    ring: [Vec<f32>; 3],
    /// Where the newest frame is.
    newest: usize,
    /// Frames since the stream (re)started, up to three.
    held: usize,
}

impl Pairing {
    /// For frames of `frame_len` floats (`3 x H x W`).
    pub fn new(frame_len: usize) -> Self {
        Self {
            ring: std::array::from_fn(|_| vec![0.0; frame_len]),
            newest: 0,
            held: 0,
        }
    }

    pub fn frame_len(&self) -> usize {
        self.ring[0].len()
    }

    /// The last pair (`back` 0) or the one before it (`back` 1), if the frames since the
    /// stream (re)started make it.
    pub fn pair(&self, back: usize) -> Option<Pair<'_>> {
        if back > 1 || self.held < back + 2 {
            return None;
        }
        let next = (self.newest + 3 - back) % 3;
        Some(Pair::new(&self.ring[(next + 2) % 3], &self.ring[next]))
    }

    /// Whether the next frame makes a pair.
    pub fn has_prev(&self) -> bool {
        self.held > 0
    }

    fn check(&self, frame: &[f32], index: u64) -> Result<()> {
        if frame.len() == self.frame_len() {
            Ok(())
        } else {
            Err(Error::FrameLen {
                frame: index,
                expected: self.frame_len(),
                found: frame.len(),
            })
        }
    }

    /// Makes `frame` the previous frame without a pair (a resumed stream's context).
    pub fn set_context(&mut self, frame: &[f32], index: u64) -> Result<()> {
        self.check(frame, index)?;
        self.held = 0;
        self.keep(frame);
        Ok(())
    }

    /// `frame` paired after the previous one (`None` for the first frame of the stream).
    pub fn push(&mut self, frame: &[f32], index: u64) -> Result<Option<Pair<'_>>> {
        self.check(frame, index)?;
        self.keep(frame);
        Ok(self.pair(0))
    }

    fn keep(&mut self, frame: &[f32]) {
        self.newest = (self.newest + 1) % 3;
        self.ring[self.newest].copy_from_slice(frame);
        self.held = (self.held + 1).min(3);
    }
}

/// The absolute pose after `pose` moved by the network's 6-vector `v`.
pub fn next_pose(pose: &Se3, v: &[f32; 6]) -> Se3 {
    pose.compose(&PoseVector::from_f32(v).to_se3())
}

/// One frame's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The network's output, `[rx, ry, rz, tx, ty, tz]`; zeros for the first frame.
    pub relative: [f32; 6],
    /// Camera-to-world, first frame = identity.
    pub pose: Se3,
}

/// The whole network over a stream of frames, in one process.
pub struct Stream {
    cnn: Box<dyn PairEncoder>,
    lstm: Box<dyn PoseRegressor>,
    threads: usize,
    pairing: Pairing,
    feature: Vec<f32>,
    frames: u64,
    pub state: LstmState,
    pub pose: Se3,
}

impl Stream {
    pub fn new(cnn: Box<dyn PairEncoder>, lstm: Box<dyn PoseRegressor>, threads: usize) -> Self {
        Self {
            pairing: Pairing::new(cnn.input_len() / 2),
            feature: vec![0.0; cnn.feature_len()],
            state: lstm.zero_state(),
            pose: Se3::IDENTITY,
            frames: 0,
            cnn,
            lstm,
            threads: threads.max(1),
        }
    }

    /// `frame`: one normalised CHW frame.
    pub fn push(&mut self, frame: &[f32]) -> Result<Step> {
        let index = self.frames;
        self.frames += 1;
        let Some(pair) = self.pairing.push(frame, index)? else {
            return Ok(Step {
                relative: [0.0; 6],
                pose: self.pose,
            });
        };
        self.cnn.encode(pair, &mut self.feature, self.threads)?;
        let v = self.lstm.step(&self.feature, &mut self.state, self.threads)?;
        self.pose = next_pose(&self.pose, &v);
        Ok(Step {
            relative: v,
            pose: self.pose,
        })
    }

    /// Computes the next pairs with another CNN implementation (the state and pairing go on).
    pub fn set_cnn(&mut self, cnn: Box<dyn PairEncoder>) {
        assert_eq!(cnn.input_len(), self.cnn.input_len(), "the same model");
        self.cnn = cnn;
    }

    /// Computes the next steps with another LSTM implementation; the state is handed over.
    pub fn set_lstm(&mut self, lstm: Box<dyn PoseRegressor>) {
        assert_eq!(lstm.input_len(), self.lstm.input_len(), "the same model");
        self.lstm = lstm;
    }

    /// The conv6 feature of the last pair.
    pub fn feature(&self) -> &[f32] {
        &self.feature
    }

    pub fn cnn_name(&self) -> &'static str {
        self.cnn.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: f32) -> Vec<f32> {
        vec![v; 6]
    }

    fn frames(p: Option<Pair<'_>>) -> Option<(f32, f32)> {
        p.map(|p| (p.prev()[0], p.next()[5]))
    }

    #[test]
    fn the_ring_pairs_the_newest_and_keeps_the_pair_before() {
        let mut p = Pairing::new(6);
        assert_eq!(frames(p.push(&frame(1.0), 0).unwrap()), None);
        assert_eq!(frames(p.push(&frame(2.0), 1).unwrap()), Some((1.0, 2.0)));
        assert_eq!(frames(p.pair(1)), None, "no pair before the first");
        for k in 3..9 {
            let v = k as f32;
            assert_eq!(frames(p.push(&frame(v), k).unwrap()), Some((v - 1.0, v)));
            assert_eq!(frames(p.pair(1)), Some((v - 2.0, v - 1.0)), "frame {k}");
        }
        p.set_context(&frame(20.0), 9).unwrap();
        assert_eq!((frames(p.pair(0)), frames(p.pair(1))), (None, None));
        assert_eq!(frames(p.push(&frame(21.0), 10).unwrap()), Some((20.0, 21.0)));
        assert!(matches!(p.push(&[0.0; 5], 11), Err(Error::FrameLen { frame: 11, .. })));
        assert_eq!(frames(p.pair(0)), Some((20.0, 21.0)), "a refused frame changes nothing");
    }
}
