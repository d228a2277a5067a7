use std::path::PathBuf;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Io(#[from] vo_io::Error),
    #[error("{} has {gt} poses but {} has {est}; KITTI files must match row for row (or carry a leading frame index)", gt_path.display(), est_path.display())]
    CountMismatch {
        gt_path: PathBuf,
        gt: usize,
        est_path: PathBuf,
        est: usize,
    },
    #[error("{}:{line}: frame index {index} has no ground-truth pose in {}", est_path.display(), gt_path.display())]
    UnknownIndex {
        est_path: PathBuf,
        line: usize,
        index: u64,
        gt_path: PathBuf,
    },
    #[error("no timestamps of {} and {} lie within {max_diff} s of each other", a.display(), b.display())]
    NoAssociation { a: PathBuf, b: PathBuf, max_diff: f64 },
    #[error("{}: ground truth is only {length:.1} m long; the shortest KITTI segment is {shortest} m, so there is no segment to evaluate", path.display())]
    NoSegments { path: PathBuf, length: f64, shortest: f64 },
    #[error("alignment is degenerate: {0}")]
    Degenerate(String),
    #[error("{0}")]
    Invalid(String),
    #[error("plot {}: {msg}", path.display())]
    Plot { path: PathBuf, msg: String },
}
