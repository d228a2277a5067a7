//! What can be wrong with a checkpoint, said in terms of what was found.

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("not a torch.save checkpoint: {0}")]
    NotACheckpoint(String),
    #[error("zip archive: {0}")]
    Zip(String),
    #[error("pickle at byte {at}: {msg}")]
    Pickle { at: usize, msg: String },
    #[error(
        "pickle at byte {at}: unexpected global `{name}`: only a state dict of tensors can be read (nothing in a pickle is ever executed)"
    )]
    Global { at: usize, name: String },
    #[error("{0}")]
    StateDict(String),
    #[error("tensor {name:?}: {msg}")]
    Tensor { name: String, msg: String },
}

pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn zip(msg: impl Into<String>) -> Error {
    Error::Zip(msg.into())
}
