pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Io(#[from] vo_io::Error),
    #[error(transparent)]
    Weights(#[from] vo_core::Error),
    #[error(transparent)]
    Cnn(#[from] vo_cnn::Error),
    #[error(transparent)]
    Lstm(#[from] vo_lstm::Error),
    /// The cause is part of the message (not a `source`), so it shows however it is printed.
    #[error("cannot read model {}: {cause}", dir.display())]
    Model { dir: std::path::PathBuf, cause: Box<Error> },
    #[error("unknown {what} implementation {name:?} (built in: {known})")]
    UnknownImpl {
        what: &'static str,
        name: String,
        known: String,
    },
    #[error("{0}")]
    Thread(String),
    #[error("{0}")]
    Import(String),
    #[error("frame {frame}: {found} floats, {expected} expected")]
    FrameLen { frame: u64, expected: usize, found: usize },
}
