//! Training DeepVO end to end (paper preset): the forward pass of vo-cnn and vo-lstm with
//! caches, their backward passes (convolution via im2col/col2im, LSTM by backprop through
//! time, Linear, dropout), the loss of eq. (5) and Adagrad / Adam.
//!
//! Pure computation on tensors; `vo-train` (the binary) does the files.

pub mod net;
pub mod optim;
