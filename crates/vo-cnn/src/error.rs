pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Weights(#[from] vo_core::Error),
    #[error("input size {height} x {width}: {reason}")]
    InputSize {
        height: usize,
        width: usize,
        reason: &'static str,
    },
    #[error("{what} needs {feature}, which this CPU does not have (or VO_ISA rules out)")]
    Unsupported { what: &'static str, feature: &'static str },
    #[error("{what}: {found} floats, {expected} expected")]
    BufferLen {
        what: &'static str,
        expected: usize,
        found: usize,
    },
}
