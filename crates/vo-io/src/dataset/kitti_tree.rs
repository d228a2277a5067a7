//! The KITTI odometry layout: `ROOT/sequences/NN/{image_2,times.txt,calib.txt}`, `ROOT/poses/NN.txt`.

use super::sequence::SequenceDir;
use crate::{Error, Result};
use std::path::Path;

/// Sequence `seq` ("00".."21") with the images of `camera` ("image_2" by KITTI habit).
pub fn kitti_sequence(root: &Path, seq: &str, camera: &str) -> Result<SequenceDir> {
    let dir = root.join("sequences").join(seq);
    if !dir.is_dir() {
        return Err(Error::dataset(&dir, format!("KITTI sequence {seq} not found")));
    }
    SequenceDir::from_parts(
        &dir,
        &dir.join(camera),
        Some(&root.join("poses").join(format!("{seq}.txt"))),
        Some(&dir.join("times.txt")),
        Some(&dir.join("calib.txt")),
    )
}

/// Names of the sequences under `ROOT/sequences`, sorted.
pub fn list_kitti_sequences(root: &Path) -> Result<Vec<String>> {
    let dir = root.join("sequences");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))? {
        let e = e.map_err(|e| Error::io(&dir, e))?;
        if e.path().is_dir()
            && let Some(n) = e.file_name().to_str()
        {
            out.push(n.to_owned());
        }
    }
    out.sort();
    Ok(out)
}
