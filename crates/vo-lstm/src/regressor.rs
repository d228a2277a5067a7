//! The LSTM as a stage is given it: one object-safe trait over every weight format, so that a
//! stream or a stage holds "an LSTM" and a swap replaces it without either knowing the format.

use crate::weights::Weight;
use crate::{LstmState, PoseLstm, Result};

/// A built LSTM implementation; see [`PoseLstm`] for what each method computes.
pub trait PoseRegressor: Send + Sync {
    /// The weight format (`f32`, `f16`).
    fn format(&self) -> &'static str;
    fn input_len(&self) -> usize;
    fn hidden(&self) -> usize;
    fn weight_bytes(&self) -> usize;
    fn zero_state(&self) -> LstmState;
    fn check_state(&self, state: &LstmState) -> Result<()>;
    /// [`PoseLstm::interleaved_each`].
    fn interleaved_each(
        &self,
        features: &[f32],
        tracks: &[usize],
        states: &mut [LstmState],
        threads: usize,
        each: &mut dyn FnMut(usize, &LstmState, [f32; 6]),
    ) -> Result<()>;

    /// [`PoseLstm::seq_each`].
    fn seq_each(
        &self,
        features: &[f32],
        steps: usize,
        state: &mut LstmState,
        threads: usize,
        each: &mut dyn FnMut(usize, &LstmState, [f32; 6]),
    ) -> Result<()> {
        self.interleaved_each(features, &vec![0; steps], std::slice::from_mut(state), threads, each)
    }

    /// [`PoseLstm::step`].
    fn step(&self, feature: &[f32], state: &mut LstmState, threads: usize) -> Result<[f32; 6]> {
        let mut y = [0.0f32; 6];
        crate::lstm::check_input(feature.len(), self.input_len())?;
        self.seq_each(feature, 1, state, threads, &mut |_, _, v| y = v)?;
        Ok(y)
    }

    /// [`PoseLstm::seq`].
    fn seq(&self, features: &[f32], steps: usize, state: &mut LstmState, threads: usize) -> Result<Vec<[f32; 6]>> {
        let mut out = Vec::with_capacity(steps);
        self.seq_each(features, steps, state, threads, &mut |_, _, v| out.push(v))?;
        Ok(out)
    }
}

impl<W: Weight> PoseRegressor for PoseLstm<W> {
    fn format(&self) -> &'static str {
        W::NAME
    }

    fn input_len(&self) -> usize {
        PoseLstm::input_len(self)
    }

    fn hidden(&self) -> usize {
        PoseLstm::hidden(self)
    }

    fn weight_bytes(&self) -> usize {
        PoseLstm::weight_bytes(self)
    }

    fn zero_state(&self) -> LstmState {
        PoseLstm::zero_state(self)
    }

    fn check_state(&self, state: &LstmState) -> Result<()> {
        PoseLstm::check_state(self, state)
    }

    fn interleaved_each(
        &self,
        features: &[f32],
        tracks: &[usize],
        states: &mut [LstmState],
        threads: usize,
        each: &mut dyn FnMut(usize, &LstmState, [f32; 6]),
    ) -> Result<()> {
        PoseLstm::interleaved_each(self, features, tracks, states, threads, each)
    }
}
