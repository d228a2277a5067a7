//! A stream of frames: consecutive frames paired for the CNN, the LSTM state carried, poses
//! chained. The pipeline's stages use [`Pairing`] and [`next_pose`] too, so both paths compute
//! the same numbers.

use crate::{Error, Result};
use vo_cnn::PairEncoder;
use vo_io::Se3;
use vo_io::geometry::PoseVector;
use vo_lstm::{LstmState, PoseRegressor};

/// The last good frame and the stacked pair buffer.
pub struct Pairing {
    frame_len: usize,
    prev: Option<Vec<f32>>,
    pair: Vec<f32>,
}

impl Pairing {
    /// For frames of `frame_len` floats (`3 x H x W`).
    pub fn new(frame_len: usize) -> Self {
        Self {
            frame_len,
            prev: None,
            pair: vec![0.0; 2 * frame_len],
        }
    }

    pub fn frame_len(&self) -> usize {
        self.frame_len
    }

    /// The pair the last [`Pairing::push`] returned.
    pub fn last_pair(&self) -> &[f32] {
        &self.pair
    }

    /// Whether the next frame makes a pair.
    pub fn has_prev(&self) -> bool {
        self.prev.is_some()
    }

    fn check(&self, frame: &[f32], index: u64) -> Result<()> {
        if frame.len() == self.frame_len {
            Ok(())
        } else {
            Err(Error::FrameLen {
                frame: index,
                expected: self.frame_len,
                found: frame.len(),
            })
        }
    }

    /// Makes `frame` the previous frame without a pair (a resumed stream's context).
    pub fn set_context(&mut self, frame: &[f32], index: u64) -> Result<()> {
        self.check(frame, index)?;
        match &mut self.prev {
            Some(p) => p.copy_from_slice(frame),
            None => self.prev = Some(frame.to_vec()),
        }
        Ok(())
    }

    /// `frame` stacked after the previous one (`None` for the first frame of the stream).
    pub fn push(&mut self, frame: &[f32], index: u64) -> Result<Option<&[f32]>> {
        self.check(frame, index)?;
        let Some(prev) = self.prev.as_mut() else {
            self.prev = Some(frame.to_vec());
            return Ok(None);
        };
        let n = self.frame_len;
        self.pair[..n].copy_from_slice(prev);
        self.pair[n..].copy_from_slice(frame);
        prev.copy_from_slice(frame);
        Ok(Some(&self.pair))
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
