pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Weights(#[from] vo_core::Error),
    #[error("{what}: {found} floats, {expected} expected")]
    BufferLen {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("{tensor}: a weight of magnitude {value} does not fit {format}")]
    Range {
        tensor: String,
        format: &'static str,
        value: f32,
    },
    #[error("LSTM state does not fit this model: {0}")]
    State(String),
}
