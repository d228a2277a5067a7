//! `--mcap FILE`: every Odometry and TF message (and with `--mcap-images` each posed frame
//! as a small CompressedImage), as ROS 2 CDR with `ros2msg` schemas, so
//! `ros2 bag play`, Foxglove and the `mcap` CLI read it. Each pose ends a chunk (flushed to
//! the file), so a kill -9 leaves a file readers open up to its last pose; a clean exit
//! writes the summary. A restart never appends to a recording: it starts `FILE.N.mcap`.

use super::msgs::{CompressedImage, Odometry, TfMessage};
use anyhow::{Context, Result, anyhow};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

const SEP: &str = "================================================================================\n";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

/// `nav_msgs/msg/Odometry` with every type it uses, as rosbag2 writes `ros2msg` schemas.
fn odometry_schema() -> String {
    [
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        HEADER,
        TIME,
        "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n",
        "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
        POINT,
        QUATERNION,
        "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n",
        "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
        VECTOR3,
    ]
    .join(SEP)
}

fn tf_schema() -> String {
    [
        "geometry_msgs/TransformStamped[] transforms\n",
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
        HEADER,
        TIME,
        "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
        VECTOR3,
        QUATERNION,
    ]
    .join(SEP)
}

fn compressed_image_schema() -> String {
    ["std_msgs/Header header\nstring format\nuint8[] data\n", HEADER, TIME].join(SEP)
}

/// A message as ROS 2 CDR: the little-endian encapsulation header, then the fields.
fn cdr<T: serde::Serialize>(m: &T) -> Result<Vec<u8>> {
    let mut v = vec![0u8, 1, 0, 0];
    v.extend(cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).map_err(|e| anyhow!("CDR: {e}"))?);
    Ok(v)
}

/// `path`, or the first `FILE.N.mcap` free when it exists.
fn fresh(path: &Path) -> PathBuf {
    if !path.exists() {
        return path.to_owned();
    }
    let stem = path.with_extension("");
    (1..)
        .map(|n| PathBuf::from(format!("{}.{n}.mcap", stem.display())))
        .find(|p| !p.exists())
        .expect("a free name")
}

pub struct Recording {
    w: mcap::Writer<BufWriter<std::fs::File>>,
    odom: Vec<u16>,
    tf: u16,
    /// Each camera's image channel, with `--mcap-images`.
    images: Vec<u16>,
    seq: u32,
    pub path: PathBuf,
}

impl Recording {
    /// A new recording at `path` (or `FILE.N.mcap`), one odometry channel per topic, and an
    /// image channel per topic in `image_topics` (none without `--mcap-images`).
    pub fn create(path: &Path, odom_topics: &[String], image_topics: &[String]) -> Result<Self> {
        let path = fresh(path);
        let f = std::fs::File::create_new(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .create(BufWriter::new(f))
            .with_context(|| format!("cannot write {}", path.display()))?;
        let none = BTreeMap::new();
        let os = w.add_schema("nav_msgs/msg/Odometry", "ros2msg", odometry_schema().as_bytes())?;
        let ts = w.add_schema("tf2_msgs/msg/TFMessage", "ros2msg", tf_schema().as_bytes())?;
        let odom = odom_topics
            .iter()
            .map(|t| w.add_channel(os, t, "cdr", &none))
            .collect::<Result<Vec<_>, _>>()?;
        let tf = w.add_channel(ts, "/tf", "cdr", &none)?;
        let images = if image_topics.is_empty() {
            Vec::new()
        } else {
            let is = w.add_schema(
                "sensor_msgs/msg/CompressedImage",
                "ros2msg",
                compressed_image_schema().as_bytes(),
            )?;
            image_topics
                .iter()
                .map(|t| w.add_channel(is, t, "cdr", &none))
                .collect::<Result<Vec<_>, _>>()?
        };
        tracing::info!("recording odometry and TF into {}", path.display());
        Ok(Self {
            w,
            odom,
            tf,
            images,
            seq: 0,
            path,
        })
    }

    /// Whether frames are recorded too.
    pub fn has_images(&self) -> bool {
        !self.images.is_empty()
    }

    /// One pose's messages (its frame first, when given), then the chunk ends on disk.
    pub fn record(
        &mut self,
        camera: usize,
        stamp_ns: u64,
        (odom, tf): (&Odometry, &TfMessage),
        image: Option<&CompressedImage>,
    ) -> Result<()> {
        let log = crate::contract::now_ns();
        let image = match (image, self.images.get(camera)) {
            (Some(m), Some(c)) => Some((*c, cdr(m)?)),
            _ => None,
        };
        let messages = [(self.odom[camera], cdr(odom)?), (self.tf, cdr(tf)?)];
        for (channel, data) in image.into_iter().chain(messages) {
            self.seq += 1;
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.seq,
                log_time: log,
                publish_time: stamp_ns,
            };
            self.w.write_to_known_channel(&header, &data)?;
        }
        self.w.flush()?;
        Ok(())
    }

    /// The summary and footer (a clean exit).
    pub fn finish(&mut self) -> Result<()> {
        self.w.finish()?;
        Ok(())
    }
}
