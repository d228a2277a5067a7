/// rerun's own errors are kept as their text, so the type is the same in a build without rerun.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(
        "this binary was built without rerun; rebuild it with `--features rerun` to use --rerun or --rerun-connect"
    )]
    NotBuilt,
    #[error("cannot open the rerun recording {target}: {message}")]
    Open { target: String, message: String },
    #[error("'{0}' is not a rerun address (expected HOST:PORT or rerun+http://HOST:PORT/proxy)")]
    Address(String),
    #[error("cannot log {entity} to rerun: {message}")]
    Log { entity: String, message: String },
    #[error("cannot flush the rerun recording: {0}")]
    Flush(String),
    #[error("no thumbnail: {0}")]
    Image(#[source] vo_io::Error),
}
