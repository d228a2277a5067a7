use crate::{ViewError, ViewTarget};
use std::path::PathBuf;

/// The command-line flags of a view, the same in every binary that has one.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ViewArgs {
    /// Log the run to a rerun recording: poses, the trajectory, frame thumbnails, timings
    /// (open it with `rerun FILE.rrd`; needs a build with `--features rerun`).
    #[arg(long, value_name = "FILE.rrd", conflicts_with = "rerun_connect")]
    pub rerun: Option<PathBuf>,
    /// Stream the same to a running rerun viewer (`rerun` listens on 127.0.0.1:9876).
    #[arg(long, value_name = "HOST:PORT")]
    pub rerun_connect: Option<String>,
}

impl ViewArgs {
    /// Where to log, if anywhere.
    pub fn target(&self) -> Result<Option<ViewTarget>, ViewError> {
        match (&self.rerun, &self.rerun_connect) {
            (Some(p), _) => Ok(Some(ViewTarget::File(p.clone()))),
            (None, Some(a)) => ViewTarget::connect(a).map(Some),
            (None, None) => Ok(None),
        }
    }
}
