//! Synthetic drives: a camera on a car through a procedural city, with exact ground truth.
//!
//! Deterministic per seed (the world, the path and every pixel), so the tests, the training
//! checks and the demo stand on data the project makes itself.

mod blocks;
mod corridor;
mod looks;
mod noise;
mod path;
mod textures;
mod trees;
mod world;

pub use looks::Looks;

pub use path::{CAMERA_HEIGHT, FRAME_DT};

use image::ImageEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use path::{CarPath, Grid, drive_poses};
use std::path::Path;
use vo_io::geometry::relative_pose;
use vo_io::poses::{fmt_f64, format_kitti_row};
use vo_io::rng::SplitMix64;
use vo_io::{Error, Result, Se3};
use world::World;

/// KITTI odometry's left camera (1241 x 376): fx = fy = 718.856, cx = 607.1928, cy = 185.2157.
const KITTI_SIZE: (f64, f64) = (1241.0, 376.0);
const KITTI_K: (f64, f64, f64, f64) = (718.856, 718.856, 607.1928, 185.2157);

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SynthConfig {
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub seed: u64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 192,
            frames: 100,
            seed: 0,
        }
    }
}

/// Ground kept clear beside a drive's road, metres beyond its sidewalks, on the left and the
/// right of the path. Real streets are often open on one side (a field, a car park, a wide
/// verge) where the grid's are walled on both: there the two sides' flow differs without any
/// turn, which a model must learn not to read as one.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OpenSides {
    pub left: f64,
    pub right: f64,
}

impl OpenSides {
    pub fn is_none(&self) -> bool {
        self.left == 0.0 && self.right == 0.0
    }
}

/// What the city has beyond the seed's plain one: open sides along a given path, trees. The
/// default is the plain city, the one every drive rendered before these had.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scenery {
    pub open: OpenSides,
    /// Street trees and park trees, and finer grass ([`trees`](crate::trees)).
    pub trees: bool,
    /// Every wall, car and patch of ground its own random texture ([`textures`](crate::textures)).
    #[serde(default)]
    pub textures: bool,
    /// Metres the car drives right of the road's centre line (along a given path: the road
    /// laid that far to its left; at most 4; in the grid: its path moved that far right, at
    /// most 3, clear of the parked cars). KITTI's car keeps to the right lane, where the right
    /// side is nearer than the left; at 0 a drive keeps to the middle.
    #[serde(default)]
    pub keep_right: f64,
}

/// Pinhole intrinsics in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// KITTI's camera scaled to `width x height`.
    pub fn kitti_like(width: u32, height: u32) -> Self {
        let (sx, sy) = (width as f64 / KITTI_SIZE.0, height as f64 / KITTI_SIZE.1);
        Self {
            fx: KITTI_K.0 * sx,
            fy: KITTI_K.1 * sy,
            cx: KITTI_K.2 * sx,
            cy: KITTI_K.3 * sy,
        }
    }

    /// The 3 x 4 projection `[K | 0]`, row-major (a `calib.txt` row).
    pub fn projection(&self) -> [f64; 12] {
        [
            self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ]
    }
}

/// The seed's street grid (the first draws of its generator).
fn street_grid(rng: &mut SplitMix64) -> Grid {
    let pitch = rng.range(45.0, 75.0);
    Grid {
        pitch,
        z0: pitch * rng.range(0.35, 0.85),
        half_width: rng.range(6.5, 7.5),
    }
}

/// The ground-plane box `(x0, x1, z0, z1)` the poses' positions span.
fn extent(poses: &[Se3]) -> (f64, f64, f64, f64) {
    poses
        .iter()
        .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(x0, x1, z0, z1), p| {
            (x0.min(p.t[0]), x1.max(p.t[0]), z0.min(p.t[2]), z1.max(p.t[2]))
        })
}

/// A drive of at least one frame, of a size the renderer takes.
fn check(config: &SynthConfig) -> Result<()> {
    if config.frames == 0 {
        return Err(Error::Invalid("a drive needs at least one frame".into()));
    }
    if config.width < 16 || config.height < 16 || config.width > 8192 || config.height > 8192 {
        return Err(Error::Invalid(format!(
            "synthetic frame size {}x{} is outside 16..=8192",
            config.width, config.height
        )));
    }
    Ok(())
}

/// `keep_right` within `max` metres of the road's centre.
fn check_keep_right(keep_right: f64, max: f64) -> Result<()> {
    if keep_right.is_nan() || keep_right.abs() > max {
        return Err(Error::Invalid(format!(
            "keep-right must be metres within ±{max} of the road's centre here, not {keep_right}"
        )));
    }
    Ok(())
}

/// A generated drive: world, intrinsics and the camera poses (first pose = identity).
pub struct Drive {
    pub config: SynthConfig,
    pub intrinsics: Intrinsics,
    /// Camera-to-world in the frame of the first camera (KITTI convention).
    pub poses: Vec<Se3>,
    world_poses: Vec<Se3>,
    world: World,
    /// The camera's response applied to every frame (plain by default).
    pub looks: Looks,
    /// Where the motion came from, for synth.json: a pose file, its first row and the rows
    /// between two frames.
    pub motion: Option<(std::path::PathBuf, usize, usize)>,
    /// What the city has beyond the plain one (for synth.json).
    pub scenery: Scenery,
}

impl Drive {
    pub fn generate(config: SynthConfig) -> Result<Self> {
        Self::generate_in(config, Scenery::default())
    }

    /// [`Drive::generate`] in a city with `scenery` (its open sides apply to given paths only).
    pub fn generate_in(config: SynthConfig, scenery: Scenery) -> Result<Self> {
        check(&config)?;
        check_keep_right(scenery.keep_right, 3.0)?;
        let mut rng = SplitMix64::new(config.seed);
        let grid = street_grid(&mut rng);
        let path = CarPath::generate(&grid, &mut rng, config.frames as f64 * 1.5 + 20.0);
        let world_poses = drive_poses(&path, config.frames, scenery.keep_right, &mut rng);
        let world = World::new(config.seed, grid, extent(&world_poses), &scenery, &mut rng);
        let first = world_poses[0];
        let mut poses: Vec<Se3> = world_poses.iter().map(|p| relative_pose(&first, p)).collect();
        poses[0] = Se3::IDENTITY;
        Ok(Self {
            config,
            intrinsics: Intrinsics::kitti_like(config.width, config.height),
            poses,
            world_poses,
            world,
            looks: Looks::default(),
            motion: None,
            scenery: Scenery {
                open: OpenSides::default(),
                ..scenery
            },
        })
    }

    /// A drive along `path` (camera-to-world poses at 10 Hz, e.g. a KITTI ground truth): the
    /// city of `config.seed` with a road laid along the path and nothing standing on it. The
    /// path is flattened onto the city's ground (its height dropped; its rotations kept), and
    /// the poses written are the ones rendered. `scenery.open` clears the ground beside it.
    pub fn along(config: SynthConfig, path: &[Se3], scenery: Scenery) -> Result<Self> {
        let open = scenery.open;
        check(&config)?;
        if !(open.left.is_finite() && open.right.is_finite() && open.left >= 0.0 && open.right >= 0.0) {
            return Err(Error::Invalid(format!("open sides must be metres >= 0, not {open:?}")));
        }
        check_keep_right(scenery.keep_right, 4.0)?;
        if path.len() != config.frames {
            return Err(Error::Invalid(format!(
                "{} poses for a drive of {} frames",
                path.len(),
                config.frames
            )));
        }
        let mut rng = SplitMix64::new(config.seed);
        let grid = street_grid(&mut rng);
        let first = path[0];
        let world_poses: Vec<Se3> = path
            .iter()
            .map(|p| {
                let mut r = relative_pose(&first, p);
                r.t[1] = 0.0;
                r
            })
            .collect();
        // The road's centre line: `keep_right` to the left of the camera (heading = its z axis
        // on the ground plane, its right (hz, -hx)).
        let ground: Vec<[f64; 2]> = world_poses
            .iter()
            .map(|p| {
                let (hx, hz) = (p.r[0][2], p.r[2][2]);
                let n = hx.hypot(hz).max(1e-9);
                [
                    p.t[0] - scenery.keep_right * hz / n,
                    p.t[2] + scenery.keep_right * hx / n,
                ]
            })
            .collect();
        let mut world = World::new(config.seed, grid, extent(&world_poses), &scenery, &mut rng);
        world.lay_road(corridor::Corridor::new(&ground, grid.half_width), open);
        Ok(Self {
            config,
            intrinsics: Intrinsics::kitti_like(config.width, config.height),
            poses: world_poses.clone(),
            world_poses,
            world,
            looks: Looks::default(),
            motion: None,
            scenery,
        })
    }

    /// The same drive seen by a camera with `looks`.
    pub fn with_looks(mut self, looks: Looks) -> Self {
        self.looks = looks;
        self
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Timestamp of frame `k` (10 Hz from 0).
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * FRAME_DT
    }

    /// Renders frame `k` as interleaved RGB8 into `rgb` (`3 * W * H` bytes).
    pub fn render_rgb(&self, k: usize, rgb: &mut [u8]) {
        let (w, h) = (self.config.width as usize, self.config.height as usize);
        assert_eq!(rgb.len(), 3 * w * h, "render buffer size");
        let pose = &self.world_poses[k];
        let Intrinsics { fx, fy, cx, cy } = self.intrinsics;
        let px_angle = 1.0 / fx;
        for v in 0..h {
            for u in 0..w {
                let dc = [(u as f64 + 0.5 - cx) / fx, (v as f64 + 0.5 - cy) / fy, 1.0];
                let n = (dc[0] * dc[0] + dc[1] * dc[1] + 1.0).sqrt();
                let r = &pose.r;
                let d = [
                    (r[0][0] * dc[0] + r[0][1] * dc[1] + r[0][2]) / n,
                    (r[1][0] * dc[0] + r[1][1] * dc[1] + r[1][2]) / n,
                    (r[2][0] * dc[0] + r[2][1] * dc[1] + r[2][2]) / n,
                ];
                let c = self.world.shade(pose.t, d, px_angle);
                let o = 3 * (v * w + u);
                for (ch, val) in c.iter().enumerate() {
                    rgb[o + ch] = (val.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                }
            }
        }
        self.looks.apply(k, rgb);
    }

    /// Renders frame `k` into a PNG file (fast compression: decoding speed matters more).
    pub fn write_png(&self, k: usize, path: &Path, rgb: &mut Vec<u8>) -> Result<()> {
        let (w, h) = (self.config.width, self.config.height);
        rgb.resize(3 * w as usize * h as usize, 0);
        self.render_rgb(k, rgb);
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let enc = PngEncoder::new_with_quality(std::io::BufWriter::new(file), CompressionType::Fast, FilterType::Sub);
        enc.write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
            .map_err(|e| Error::io(path, std::io::Error::other(e)))
    }

    /// Writes the sequence directory: `image_2/NNNNNN.png`, `poses.txt`, `times.txt`,
    /// `calib.txt`, `synth.json`. Renders on `threads` threads; `on_frame` runs after each.
    pub fn write_sequence(&self, dir: &Path, threads: usize, on_frame: &(dyn Fn() + Sync)) -> Result<()> {
        let img_dir = dir.join("image_2");
        std::fs::create_dir_all(&img_dir).map_err(|e| Error::io(&img_dir, e))?;
        self.write_metadata(dir)?;
        let next = std::sync::atomic::AtomicUsize::new(0);
        let threads = threads.clamp(1, self.len());
        std::thread::scope(|s| {
            let workers: Vec<_> = (0..threads)
                .map(|_| {
                    s.spawn(|| -> Result<()> {
                        let mut buf = Vec::new();
                        loop {
                            let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if k >= self.len() {
                                return Ok(());
                            }
                            self.write_png(k, &img_dir.join(frame_name(k)), &mut buf)?;
                            on_frame();
                        }
                    })
                })
                .collect();
            workers
                .into_iter()
                .try_for_each(|w| w.join().expect("render thread panicked"))
        })
    }

    /// `poses.txt`, `times.txt`, `calib.txt` and `synth.json` (no images).
    pub fn write_metadata(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let write = |name: &str, text: String| {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| Error::io(&p, e))
        };
        write(
            "poses.txt",
            self.poses.iter().map(|p| format_kitti_row(p) + "\n").collect(),
        )?;
        write(
            "times.txt",
            (0..self.len()).map(|k| fmt_f64(self.time(k)) + "\n").collect(),
        )?;
        let proj: Vec<String> = self.intrinsics.projection().iter().map(|v| fmt_f64(*v)).collect();
        write("calib.txt", format!("P0: {}\nP2: {}\n", proj.join(" "), proj.join(" ")))?;
        let meta = serde_json::json!({
            "generator": "vo-synth",
            "version": env!("CARGO_PKG_VERSION"),
            "config": self.config,
            "frame_rate_hz": 1.0 / FRAME_DT,
        });
        let mut meta = meta;
        if !self.looks.is_plain() {
            meta["looks"] = serde_json::json!(self.looks);
        }
        if !self.scenery.open.is_none() {
            meta["open_sides_m"] = serde_json::json!(self.scenery.open);
        }
        if self.scenery.trees {
            meta["trees"] = serde_json::json!(true);
        }
        if self.scenery.textures {
            meta["textures"] = serde_json::json!(true);
        }
        if self.scenery.keep_right != 0.0 {
            meta["keep_right_m"] = serde_json::json!(self.scenery.keep_right);
        }
        if let Some((file, start, every)) = &self.motion {
            meta["motion"] = serde_json::json!({ "poses": file, "first_row": start, "every": every });
        }
        write("synth.json", serde_json::to_string_pretty(&meta).expect("json") + "\n")
    }
}

/// KITTI-style frame file name: `000042.png`.
pub fn frame_name(k: usize) -> String {
    format!("{k:06}.png")
}

#[cfg(test)]
mod tests;
