//! A sequence directory: images plus optional ground truth, times and calibration.

use super::calib::{Calib, read_calib, read_times};
use super::camera_dir::list_images;
use crate::poses::read_kitti;
use crate::{Error, Result, Se3};
use std::path::{Path, PathBuf};

/// Image folders looked for, in order, when none is given.
pub const IMAGE_DIR_CANDIDATES: [&str; 4] = ["image_2", "image_0", "image_l", "images"];

#[derive(Clone, Debug)]
pub struct SequenceDir {
    pub root: PathBuf,
    pub image_dir: PathBuf,
    pub images: Vec<PathBuf>,
    pub poses: Option<Vec<Se3>>,
    pub times: Option<Vec<f64>>,
    pub calib: Option<Calib>,
}

impl SequenceDir {
    /// Opens `root`; `image_dir` (relative to `root`, or absolute) overrides the search.
    pub fn open(root: &Path, image_dir: Option<&Path>) -> Result<Self> {
        if !root.is_dir() {
            return Err(Error::dataset(root, "sequence directory does not exist"));
        }
        let image_dir = match image_dir {
            Some(d) => root.join(d),
            None => IMAGE_DIR_CANDIDATES
                .iter()
                .map(|c| root.join(c))
                .find(|p| p.is_dir())
                .ok_or_else(|| {
                    Error::dataset(
                        root,
                        format!("no image folder (looked for {})", IMAGE_DIR_CANDIDATES.join(", ")),
                    )
                })?,
        };
        Self::from_parts(
            root,
            &image_dir,
            Some(&root.join("poses.txt")),
            Some(&root.join("times.txt")),
            Some(&root.join("calib.txt")),
        )
    }

    /// Builds from explicit paths; optional files that do not exist are skipped.
    pub fn from_parts(
        root: &Path,
        image_dir: &Path,
        poses: Option<&Path>,
        times: Option<&Path>,
        calib: Option<&Path>,
    ) -> Result<Self> {
        let images = list_images(image_dir)?;
        if images.is_empty() {
            return Err(Error::dataset(image_dir, "image folder holds no PNG or JPEG files"));
        }
        let existing = |p: Option<&Path>| p.filter(|p| p.exists()).map(Path::to_path_buf);
        let poses = match existing(poses) {
            Some(p) => {
                let k = read_kitti(&p)?;
                if k.poses.len() != images.len() {
                    return Err(Error::dataset(
                        &p,
                        format!(
                            "{} poses for {} images in {}",
                            k.poses.len(),
                            images.len(),
                            image_dir.display()
                        ),
                    ));
                }
                Some(k.poses)
            }
            None => None,
        };
        let times = match existing(times) {
            Some(p) => {
                let t = read_times(&p)?;
                if t.len() != images.len() {
                    return Err(Error::dataset(
                        &p,
                        format!("{} timestamps for {} images", t.len(), images.len()),
                    ));
                }
                Some(t)
            }
            None => None,
        };
        let calib = existing(calib).map(|p| read_calib(&p)).transpose()?;
        Ok(Self {
            root: root.to_path_buf(),
            image_dir: image_dir.to_path_buf(),
            images,
            poses,
            times,
            calib,
        })
    }

    pub fn len(&self) -> usize {
        self.images.len()
    }

    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// Ground truth, or an error naming the folder when there is none.
    pub fn require_poses(&self) -> Result<&[Se3]> {
        self.poses
            .as_deref()
            .ok_or_else(|| Error::dataset(&self.root, "no poses.txt (ground truth is needed here)"))
    }
}
