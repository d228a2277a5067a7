//! A recorded image folder to a trajectory, in one process (`vo-infer`, and the reference the
//! pipeline's output is compared with byte for byte).

use crate::{CnnImpl, DeepVo, LstmImpl, Result, Stream};
use std::path::{Path, PathBuf};
use vo_io::Se3;
use vo_io::poses::format_kitti_row;

/// What to run on which frames.
pub struct Offline<'a> {
    pub images: &'a [PathBuf],
    pub threads: usize,
    pub cnn: CnnImpl,
    pub lstm: LstmImpl,
}

/// One pose per image (first = identity) and the network output per step k ≥ 1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inferred {
    pub poses: Vec<Se3>,
    pub relative: Vec<[f32; 6]>,
}

impl Inferred {
    /// KITTI rows, as `vo-infer --out` and the daemon write them.
    pub fn kitti_text(&self) -> String {
        self.poses.iter().map(|p| format_kitti_row(p) + "\n").collect()
    }

    /// `rx ry rz tx ty tz` per step, as `vo-infer --relative` writes them.
    pub fn relative_text(&self) -> String {
        self.relative
            .iter()
            .map(|v| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ") + "\n")
            .collect()
    }
}

/// Runs every image through the network with the LSTM state carried across the sequence;
/// `progress` is called after each frame.
pub fn infer(model: DeepVo, run: &Offline<'_>, progress: &dyn Fn()) -> Result<Inferred> {
    let mut decoder = model.decoder()?;
    let DeepVo { encoder, lstm, .. } = model;
    let lstm = run.lstm.build(lstm);
    let mut stream = Stream::new(run.cnn.build(encoder), &lstm, run.threads);
    let mut frame = vec![0.0f32; decoder.size().frame_len()];
    let mut out = Inferred::default();
    for (k, path) in run.images.iter().enumerate() {
        decoder.decode_file(path, &mut frame)?;
        let step = stream.push(&frame)?;
        if k > 0 {
            out.relative.push(step.relative);
        }
        out.poses.push(step.pose);
        progress();
    }
    Ok(out)
}

/// [`infer`] on a folder's images in natural order.
pub fn infer_folder(model_dir: &Path, images: &Path, threads: usize, cnn: CnnImpl, lstm: LstmImpl) -> Result<Inferred> {
    let list = vo_io::dataset::list_images(images)?;
    let run = Offline {
        images: &list,
        threads,
        cnn,
        lstm,
    };
    infer(DeepVo::load(model_dir)?, &run, &|| {})
}
