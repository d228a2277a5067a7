//! DeepVO end to end. Today: [`engine`], the encoder and LSTM loaded from a model directory
//! and run in one process (the reference path behind `vo-infer`), and `vo-model` to create and
//! inspect model directories. The multi-process pipeline (#6) will build on the same engine.

pub mod contract;
pub mod engine;
pub mod link;
pub mod stages;
pub mod supervisor;
