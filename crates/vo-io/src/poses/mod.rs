//! Pose files: KITTI (`r00 r01 r02 tx r10 ... tz`, optionally a leading frame index) and TUM
//! (`t tx ty tz qx qy qz qw`). Numbers are written in the shortest form that reads back to the
//! same f64, so read → write → read is exact.

mod kitti;
mod number;
mod tum;

pub use kitti::{KittiPoses, format_kitti_row, parse_kitti, read_kitti, write_kitti};
pub use number::{fmt_f64, parse_floats, read_text};
pub use tum::{TumPose, format_tum_row, parse_tum, read_tum, write_tum};

/// Which trajectory format a file is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseFormat {
    Kitti,
    Tum,
}

impl std::fmt::Display for PoseFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PoseFormat::Kitti => "kitti",
            PoseFormat::Tum => "tum",
        })
    }
}

impl std::str::FromStr for PoseFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "kitti" => Ok(PoseFormat::Kitti),
            "tum" => Ok(PoseFormat::Tum),
            other => Err(format!("unknown pose format {other:?} (expected kitti or tum)")),
        }
    }
}
