//! Training DeepVO end to end (paper preset): the forward pass of vo-cnn and vo-lstm with
//! caches, their backward passes (convolution via im2col/col2im, LSTM by backprop through
//! time, Linear, dropout), the loss of eq. (5), Adagrad / Adam, the weights' moving average, and the loop around them.
//!
//! `net`, `optim`, `average` and `trainer` are pure computation; `data` decodes sequence directories
//! through vo-io; the `vo-train` binary does the rest of the files.

pub mod average;
pub mod data;
pub mod net;
pub mod optim;
pub mod trainer;
