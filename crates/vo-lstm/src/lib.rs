//! DeepVO's recurrent pose regressor: two stacked LSTMs and a Linear(hidden → 6) head.
//! Nothing is implemented yet: the engine issue (#4) brings the stateful `step` API, the
//! batched sequence API and weight loading.
