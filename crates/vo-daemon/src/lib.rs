//! The multi-process DeepVO pipeline —
//! [`contract`] (the one service contract), [`link`] (lossless iceoryx2 channels), [`stages`]
//! (decode, CNN, LSTM processes) and [`supervisor`] (`vo-daemon run`: spawn, restart, swap,
//! resume); and [`demo`], the first-run demo on a synthetic drive.

pub mod contract;
pub mod demo;
pub mod link;
pub mod stage_cli;
pub mod stages;
pub mod supervisor;
