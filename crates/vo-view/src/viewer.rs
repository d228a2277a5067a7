use crate::log::log_at;
use crate::thumbnails::Thumbnails;
use crate::trajectory::Trajectory;
use crate::{At, FramePolicy};
use crate::{ViewError, ViewTarget};
use rerun::{EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;
use vo_io::Se3;

const ESTIMATE: [u8; 4] = [255, 140, 0, 255];
/// The longest [`Viewer::finish`] waits for the file or viewer.
pub const FLUSH: std::time::Duration = std::time::Duration::from_secs(5);
const GROUND_TRUTH: [u8; 4] = [120, 200, 120, 255];

/// A run's view. Logging is cheap (rerun batches and writes on its own threads) and
/// `&self`, so the streams of a daemon share one viewer.
pub struct Viewer {
    rec: RecordingStream,
    paths: Mutex<HashMap<String, Trajectory>>,
    frames: Option<Thumbnails>,
    target: ViewTarget,
}

fn entity(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| EntityPathPart::new(*p)).collect())
}

fn position(p: &Se3) -> [f32; 3] {
    p.t.map(|v| v as f32)
}

impl Viewer {
    /// `frames`: whether (and how) frame thumbnails are logged.
    pub fn open(target: &ViewTarget, app: &'static str, frames: Option<FramePolicy>) -> Result<Self, ViewError> {
        let builder = RecordingStreamBuilder::new(app);
        let rec = match target {
            ViewTarget::File(p) => builder.save(p),
            ViewTarget::Connect(url) => builder.connect_grpc_opts(url.clone()),
        }
        .map_err(|e| ViewError::Open {
            target: target.to_string(),
            message: e.to_string(),
        })?;
        rec.log_static("world", &rerun::ViewCoordinates::RDF())
            .map_err(|e| ViewError::Log {
                entity: "world".into(),
                message: e.to_string(),
            })?;
        Ok(Self {
            frames: frames.map(|p| Thumbnails::start(rec.clone(), p)),
            rec,
            paths: Mutex::default(),
            target: target.clone(),
        })
    }

    pub fn target(&self) -> &ViewTarget {
        &self.target
    }

    /// The camera's pose (camera → world, KITTI axes) and the path so far.
    pub fn pose(&self, stream: &str, at: At, pose: &Se3) -> Result<(), ViewError> {
        let r = &pose.r;
        let columns: [[f32; 3]; 3] = std::array::from_fn(|c| [r[0][c], r[1][c], r[2][c]].map(|v| v as f32));
        let camera = rerun::Transform3D::from_translation_mat3x3(position(pose), columns);
        log_at(&self.rec, &at, entity(&["world", stream, "camera"]), &camera)?;
        let mut paths = self.paths.lock().unwrap_or_else(|e| e.into_inner());
        let (k, points) = paths.entry(stream.to_owned()).or_default().push(position(pose));
        let strip = rerun::LineStrips3D::new([points.iter().copied()])
            .with_colors([ESTIMATE])
            .with_radii([rerun::Radius::new_ui_points(1.5)]);
        log_at(
            &self.rec,
            &at,
            entity(&["world", stream, "trajectory", &k.to_string()]),
            &strip,
        )
    }

    /// A thumbnail of the frame file (on the thumbnail thread; see [`FramePolicy`]).
    pub fn frame(&self, stream: &str, at: At, path: &Path) {
        if let Some(t) = &self.frames {
            t.send((entity(&["frames", stream]), at, path.to_owned()));
        }
    }

    /// A timing (ms) as a scalar series `timings/<stream>/<name>`.
    pub fn timing(&self, stream: &str, at: At, name: &str, ms: f64) -> Result<(), ViewError> {
        log_at(
            &self.rec,
            &at,
            entity(&["timings", stream, name]),
            &rerun::Scalars::single(ms),
        )
    }

    /// A whole reference path (ground truth), for every time.
    pub fn reference(&self, stream: &str, poses: &[Se3]) -> Result<(), ViewError> {
        let strip = rerun::LineStrips3D::new([poses.iter().map(position)])
            .with_colors([GROUND_TRUTH])
            .with_radii([rerun::Radius::new_ui_points(1.5)]);
        let path = entity(&["world", stream, "ground_truth"]);
        let name = path.to_string();
        self.rec.log_static(path, &strip).map_err(|e| ViewError::Log {
            entity: name,
            message: e.to_string(),
        })
    }

    /// Waits for thumbnails in flight and for everything to reach the file or viewer (at
    /// most [`FLUSH`]: a viewer that went away must not hold up an exit); returns how many
    /// frames got no thumbnail because the thread was busy.
    pub fn finish(mut self) -> Result<u64, ViewError> {
        let dropped = self.frames.as_mut().map_or(0, Thumbnails::finish);
        self.rec
            .flush_with_timeout(FLUSH)
            .map_err(|e| ViewError::Flush(e.to_string()))?;
        Ok(dropped)
    }
}
