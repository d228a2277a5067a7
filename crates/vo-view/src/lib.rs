//! A live view of a VO run in [rerun](https://rerun.io): per frame the camera pose, the
//! trajectory so far, a thumbnail of the frame and timings as scalars; ground truth beside
//! the estimate. An edge crate: the binaries hand it poses and file paths. rerun itself is
//! behind the `rerun` feature (≈ 500 crates, several minutes to build); without it the same
//! API is there and [`Viewer::open`] says how to get a build that has it.
//!
//! Entities: `world` (KITTI's camera axes, x right, y down, z forward), per stream
//! `world/<stream>/camera` (camera → world), `world/<stream>/trajectory/<k>` (the path in
//! strips of [`trajectory::STRIP`] points, so a frame logs a bounded amount however long the
//! run), `world/<stream>/ground_truth`, `frames/<stream>` and `timings/<stream>/<name>` (ms).
//! Timelines: `frame` (sequence) and, where known, `capture` (the file's time).

#[cfg(not(feature = "rerun"))]
mod absent;
#[cfg(feature = "cli")]
mod args;
mod at;
mod error;
#[cfg(feature = "rerun")]
mod log;
mod policy;
mod target;
#[cfg(feature = "rerun")]
mod thumbnails;
pub mod trajectory;
#[cfg(feature = "rerun")]
mod viewer;

#[cfg(not(feature = "rerun"))]
pub use absent::Viewer;
#[cfg(feature = "cli")]
pub use args::ViewArgs;
pub use at::At;
pub use error::ViewError;
pub use policy::FramePolicy;
pub use target::ViewTarget;
#[cfg(feature = "rerun")]
pub use viewer::Viewer;
