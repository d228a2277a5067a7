//! Where frames and poses live on disk.
//!
//! - a *sequence directory*: an image folder (`image_2/`, `image_0/`, `image_l/`, `images/` or
//!   given) plus optional `poses.txt` (KITTI), `times.txt`, `calib.txt`;
//! - the KITTI odometry tree: `sequences/NN/image_2`, `poses/NN.txt`;
//! - a *camera directory*: images whose natural sort order is capture order.

mod calib;
mod camera_dir;
mod kitti_tree;
mod natural_sort;
mod sequence;

pub use calib::{Calib, read_calib, read_times};
pub use camera_dir::{count_images, is_image_name, list_images};
pub use kitti_tree::{kitti_sequence, list_kitti_sequences};
pub use natural_sort::{natural_cmp, natural_sort};
pub use sequence::{IMAGE_DIR_CANDIDATES, SequenceDir};
