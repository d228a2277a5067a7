//! The daemon on a ROS 2 network: `nav_msgs/msg/Odometry` per pose and TF (`odom → camera`),
//! over DDS with ROS 2's naming (topic `rt/…`, type `nav_msgs::msg::dds_::Odometry_`), no
//! ROS installation needed. Poses go out after their row is durable, in ROS body axes (REP
//! 103: x forward, y left, z up; `odom` is frame 0's body axes). The stamp is the frame's
//! capture time: the image file's modification time (a topic camera's: its image stamp).
//! Image topics are cameras too ([`spool`]). Behind the `ros2` feature; without it the
//! options are refused with how to get a build that has it.

#[cfg(feature = "ros2")]
mod image;
pub mod msgs;
mod odometry;
#[cfg(feature = "ros2")]
mod recording;
pub mod spool;

#[cfg(feature = "ros2")]
mod dds;
#[cfg(feature = "ros2")]
pub use dds::{Ros2Out, subscribe};

#[cfg(not(feature = "ros2"))]
mod absent;
#[cfg(not(feature = "ros2"))]
pub use absent::{Ros2Out, subscribe};

pub use odometry::{odometry, transform};

/// What to publish, from `--ros2-odom`, `--ros2-tf` and `--ros2-frames`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ros2Options {
    /// Odometry topic (`/vo/odom`); with several cameras each gets `/vo/NAME/odom`.
    pub odom: Option<String>,
    /// Publish `odom → camera` on `/tf`.
    pub tf: bool,
    /// The parent and child frame ids.
    pub odom_frame: String,
    pub child_frame: String,
    /// Record every Odometry and TF message into this MCAP file.
    pub mcap: Option<std::path::PathBuf>,
    /// Record each posed frame too, as a small CompressedImage.
    pub mcap_images: bool,
}

impl Ros2Options {
    pub fn wanted(&self) -> bool {
        self.odom.is_some() || self.tf || self.mcap.is_some()
    }

    /// Camera `name`'s odometry topic: the given one with one camera, else the camera's
    /// name before its last part (`/vo/odom` → `/vo/front/odom`).
    pub fn odom_topic(&self, name: &str, cameras: usize) -> Option<String> {
        let t = self.odom.as_ref()?;
        if cameras == 1 {
            return Some(t.clone());
        }
        Some(match t.rsplit_once('/') {
            Some((dir, last)) => format!("{dir}/{name}/{last}"),
            None => format!("{name}/{t}"),
        })
    }

    /// Camera `name`'s recorded images: beside its odometry topic (`/vo/odom` →
    /// `/vo/image/compressed`; `/vo/odom` is the topic when none is published).
    pub fn image_topic(&self, name: &str, cameras: usize) -> String {
        let with = Ros2Options {
            odom: self.odom.clone().or_else(|| Some("/vo/odom".into())),
            ..self.clone()
        };
        let odom = with.odom_topic(name, cameras).expect("a topic");
        match odom.rsplit_once('/') {
            Some((dir, _)) => format!("{dir}/image/compressed"),
            None => "image/compressed".into(),
        }
    }

    /// Camera `name`'s child frame: the given one with one camera, else `CHILD_NAME`.
    pub fn child_frame(&self, name: &str, cameras: usize) -> String {
        if cameras == 1 {
            self.child_frame.clone()
        } else {
            format!("{}_{name}", self.child_frame)
        }
    }
}

/// `ODOM,CHILD` of `--ros2-frames`.
pub fn parse_frames(s: &str) -> Result<(String, String), String> {
    let ok = |f: &str| {
        !f.is_empty() && !f.starts_with('/') && f.chars().all(|c| c.is_ascii_alphanumeric() || "_/".contains(c))
    };
    match s.split_once(',') {
        Some((a, b)) if ok(a) && ok(b) && a != b => Ok((a.to_owned(), b.to_owned())),
        _ => Err(format!(
            "{s:?}: two different frame ids, ODOM,CHILD (letters, digits, _ and /, no leading /)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_and_frames_per_camera() {
        let o = Ros2Options {
            odom: Some("/vo/odom".into()),
            tf: true,
            odom_frame: "odom".into(),
            child_frame: "camera".into(),
            mcap: None,
            mcap_images: false,
        };
        assert_eq!(o.image_topic("front", 1), "/vo/image/compressed");
        assert_eq!(o.image_topic("front", 2), "/vo/front/image/compressed");
        assert_eq!(o.odom_topic("front", 1).unwrap(), "/vo/odom");
        assert_eq!(o.odom_topic("front", 2).unwrap(), "/vo/front/odom");
        assert_eq!(o.child_frame("front", 2), "camera_front");
        assert_eq!(parse_frames("odom,base").unwrap(), ("odom".into(), "base".into()));
        assert!(parse_frames("odom").is_err() && parse_frames("/odom,x").is_err() && parse_frames("a,a").is_err());
    }
}
