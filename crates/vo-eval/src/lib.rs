//! Trajectory evaluation that agrees with the reference tools.
//!
//! - [`kitti`]: the KITTI odometry metric with the devkit's semantics (`evaluate_odometry.cpp`):
//!   t_rel (%) and r_rel (°/100 m) over 100..800 m segments, by length and by speed, per
//!   sequence and over several sequences (pooled like `stats.txt`, or the mean of sequences).
//! - [`ape`] and [`rpe`]: absolute and relative pose errors defined as `evo` defines them,
//!   with [`align`]ment none | scale | SE(3) | Sim(3) (Umeyama).
//! - [`trajectory`]: loading KITTI/TUM files and pairing them (frame index or timestamps).
//! - [`plot`]: bird's-eye trajectories and error curves (PNG and SVG).
//!
//! The library reads files only through vo-io and writes only the plots it is asked for.

pub mod align;
pub mod ape;
pub mod baselines;
pub mod devkit;
pub mod error;
pub mod kitti;
#[cfg(feature = "plot")]
pub mod plot;
pub mod rpe;
pub mod stats;
mod svd3;
pub mod trajectory;

pub use error::{Error, Result};
pub use stats::ErrorStats;
