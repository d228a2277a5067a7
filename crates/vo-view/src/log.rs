//! One log call with the times every entity of a run carries (used by the viewer and the
//! thumbnail thread alike).

use crate::{At, ViewError};
use rerun::{EntityPath, RecordingStream};

/// Times are per thread in rerun: each log sets all of its own.
pub(crate) fn log_at<AS: ?Sized + rerun::AsComponents>(
    rec: &RecordingStream,
    at: &At,
    path: EntityPath,
    what: &AS,
) -> Result<(), ViewError> {
    rec.reset_time();
    rec.set_time_sequence("frame", at.frame as i64);
    if let Some(ns) = at.capture_ns {
        rec.set_timestamp_nanos_since_epoch("capture", ns as i64);
    }
    let entity = path.to_string();
    rec.log(path, what).map_err(|e| ViewError::Log {
        entity,
        message: e.to_string(),
    })
}
