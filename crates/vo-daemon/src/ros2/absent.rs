//! Without the `ros2` feature: the same API, refusing to start.

use super::Ros2Options;
use vo_io::Se3;

pub struct Ros2Out;

impl Ros2Out {
    pub fn open(_: &Ros2Options, _: &[String]) -> anyhow::Result<Self> {
        anyhow::bail!(
            "this vo-daemon was built without ROS 2: build it with `cargo build --release -p vo-daemon --features ros2`"
        )
    }

    pub fn publish(&self, _: usize, _: u64, _: &Se3, _: &std::path::Path) {}
}

/// Without ROS 2 there is no topic to subscribe to.
pub fn subscribe(_: &crate::camera::Topic, _: &std::path::Path) -> anyhow::Result<()> {
    anyhow::bail!(
        "a ROS 2 topic camera needs a vo-daemon built with ROS 2: `cargo build --release -p vo-daemon --features ros2`"
    )
}
