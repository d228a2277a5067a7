//! The publishers, on ros2-client (RustDDS): one participant in `ROS_DOMAIN_ID`, one node,
//! odometry reliable and keep-last 10, `/tf` as tf2 publishes it (reliable, keep-last 100).

use super::Ros2Options;
use super::msgs::{Odometry, TfMessage};
use anyhow::{Context as _, Result, anyhow};
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile};
use std::sync::Mutex;
use vo_io::Se3;

pub struct Ros2Out {
    opt: Ros2Options,
    cameras: Vec<String>,
    odom: Vec<Option<Publisher<Odometry>>>,
    tf: Option<Publisher<TfMessage>>,
    /// Each camera's last pose and stamp, for the twist.
    last: Mutex<Vec<Option<(Se3, u64)>>>,
    /// Whether a publish failed already (said once).
    failed: Mutex<bool>,
    recording: Option<Mutex<super::recording::Recording>>,
    _node: Option<Node>,
}

impl Drop for Ros2Out {
    fn drop(&mut self) {
        if let Some(r) = &self.recording {
            let mut r = r.lock().expect("not poisoned");
            if let Err(e) = r.finish() {
                tracing::warn!("{}: cannot finish the recording: {e:#}", r.path.display());
            }
        }
    }
}

fn qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(ros2_client::qos::WhenFull::DEFAULT)
        .durability(ros2_client::qos::Durability::Volatile)
        .history(ros2_client::qos::History::KeepLast { depth })
}

/// `/a/b/name` as ros2-client's namespace and base name.
fn name(topic: &str) -> Result<Name> {
    let t = if topic.starts_with('/') {
        topic.to_owned()
    } else {
        format!("/{topic}")
    };
    let (ns, base) = t.rsplit_once('/').expect("starts with /");
    Name::new(if ns.is_empty() { "/" } else { ns }, base).map_err(|e| anyhow!("ROS 2 topic {topic:?}: {e:?}"))
}

fn domain() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .with_context(|| format!("ROS_DOMAIN_ID={v:?}: a number from 0 to 232")),
        _ => Ok(0),
    }
}

type Publishers = (Node, Vec<Option<Publisher<Odometry>>>, Option<Publisher<TfMessage>>);

/// A node `name` of its own DDS participant in `ROS_DOMAIN_ID`.
fn node(name: &str) -> Result<Node> {
    domain_context()?
        .new_node(
            NodeName::new("/", name).map_err(|e| anyhow!("{e:?}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| anyhow!("cannot create the ROS 2 node: {e:?}"))
}

/// The node and the publishers `opt` asks for.
fn publishers(opt: &Ros2Options, cameras: &[String]) -> Result<Publishers> {
    let domain = domain()?;
    let mut node = node("vo_daemon")?;
    let mut odom = Vec::new();
    for c in cameras {
        odom.push(match opt.odom_topic(c, cameras.len()) {
            Some(t) => {
                let topic = node
                    .create_topic(&name(&t)?, MessageTypeName::new("nav_msgs", "Odometry"), &qos(10))
                    .map_err(|e| anyhow!("ROS 2 topic {t}: {e:?}"))?;
                Some(
                    node.create_publisher(&topic, None)
                        .map_err(|e| anyhow!("ROS 2 publisher on {t}: {e:?}"))?,
                )
            }
            None => None,
        });
    }
    let tf = if opt.tf {
        let topic = node
            .create_topic(&name("/tf")?, MessageTypeName::new("tf2_msgs", "TFMessage"), &qos(100))
            .map_err(|e| anyhow!("ROS 2 topic /tf: {e:?}"))?;
        Some(
            node.create_publisher(&topic, None)
                .map_err(|e| anyhow!("ROS 2 publisher on /tf: {e:?}"))?,
        )
    } else {
        None
    };
    tracing::info!(
        "ROS 2 (DDS domain {domain}): odometry {:?}, tf {}",
        cameras
            .iter()
            .map(|c| opt.odom_topic(c, cameras.len()))
            .collect::<Vec<_>>(),
        opt.tf
    );
    Ok((node, odom, tf))
}

impl Ros2Out {
    /// Joins the ROS 2 network (if anything is to be published) and creates the publishers
    /// and the recording `opt` asks for.
    pub fn open(opt: &Ros2Options, cameras: &[String]) -> Result<Self> {
        let (node, odom, tf) = if opt.odom.is_some() || opt.tf {
            let (node, odom, tf) = publishers(opt, cameras)?;
            (Some(node), odom, tf)
        } else {
            (None, cameras.iter().map(|_| None).collect(), None)
        };
        let recording = match &opt.mcap {
            Some(p) => {
                let with = Ros2Options {
                    odom: opt.odom.clone().or_else(|| Some("/vo/odom".into())),
                    ..opt.clone()
                };
                let topics: Vec<String> = cameras
                    .iter()
                    .map(|c| with.odom_topic(c, cameras.len()).expect("a topic"))
                    .collect();
                let images: Vec<String> = match opt.mcap_images {
                    true => cameras.iter().map(|c| opt.image_topic(c, cameras.len())).collect(),
                    false => Vec::new(),
                };
                Some(Mutex::new(super::recording::Recording::create(p, &topics, &images)?))
            }
            None => None,
        };
        Ok(Self {
            opt: opt.clone(),
            cameras: cameras.to_vec(),
            last: Mutex::new(vec![None; cameras.len()]),
            failed: Mutex::new(false),
            odom,
            tf,
            recording,
            _node: node,
        })
    }

    /// Publishes camera `camera`'s pose (camera axes) stamped `stamp_ns`, posed from the image
    /// file `frame`; a failure is logged once and never stops the trajectory.
    pub fn publish(&self, camera: usize, stamp_ns: u64, pose: &Se3, frame: &std::path::Path) {
        let n = self.cameras.len();
        let Some(name) = self.cameras.get(camera) else { return };
        let child = self.opt.child_frame(name, n);
        let prev = {
            let mut last = self.last.lock().expect("not poisoned");
            last[camera].replace((*pose, stamp_ns))
        };
        let dt = prev.map(|(_, s)| stamp_ns.saturating_sub(s) as f64 * 1e-9);
        let mut errors = Vec::new();
        let prev = prev.as_ref().map(|(p, _)| p).zip(dt);
        let odom = super::odometry(stamp_ns, pose, prev, &self.opt.odom_frame, &child);
        let tf = TfMessage {
            transforms: vec![super::transform(stamp_ns, pose, &self.opt.odom_frame, &child)],
        };
        if let Some(r) = &self.recording {
            let mut r = r.lock().expect("not poisoned");
            let image = r.has_images().then(|| super::image::thumbnail(frame, 320));
            let image = match image {
                Some(Ok(data)) => Some(super::msgs::CompressedImage {
                    header: super::msgs::Header {
                        stamp: super::msgs::Time::from_ns(stamp_ns),
                        frame_id: child.clone(),
                    },
                    format: "jpeg".into(),
                    data,
                }),
                Some(Err(e)) => {
                    errors.push(format!("recording {}: {e}", frame.display()));
                    None
                }
                None => None,
            };
            if let Err(e) = r.record(camera, stamp_ns, (&odom, &tf), image.as_ref()) {
                errors.push(format!("recording: {e:#}"));
            }
        }
        if let Some(p) = &self.odom[camera]
            && let Err(e) = p.publish(odom)
        {
            errors.push(format!("odometry: {e:?}"));
        }
        if let Some(p) = &self.tf
            && let Err(e) = p.publish(tf)
        {
            errors.push(format!("tf: {e:?}"));
        }
        if !errors.is_empty() {
            let mut f = self.failed.lock().expect("not poisoned");
            if !*f {
                *f = true;
                tracing::warn!(
                    "ROS 2 publish failed ({}); the trajectory files go on",
                    errors.join("; ")
                );
            }
        }
    }
}

fn domain_context() -> Result<Context> {
    let domain = domain()?;
    Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow!("cannot join ROS 2 domain {domain}: {e:?}"))
}

/// Subscribes to a topic camera (best effort, so sensor-data and reliable publishers both
/// match) and spools every image it receives into `dir`, on a thread of its own for the
/// daemon's lifetime.
pub fn subscribe(topic: &crate::camera::Topic, dir: &std::path::Path) -> Result<()> {
    use super::msgs::{CompressedImage, Image};
    let mut node = node("vo_daemon_camera")?;
    let qos = QosProfile::subscription_default()
        .reliability_best_effort()
        .history(ros2_client::qos::History::KeepLast { depth: 100 });
    let kind = if topic.compressed { "CompressedImage" } else { "Image" };
    let t = node
        .create_topic(&name(&topic.name)?, MessageTypeName::new("sensor_msgs", kind), &qos)
        .map_err(|e| anyhow!("ROS 2 topic {}: {e:?}", topic.name))?;
    let dir = dir.to_owned();
    let what = topic.name.clone();
    if topic.compressed {
        let sub = node
            .create_subscription::<CompressedImage>(&t, Some(qos))
            .map_err(|e| anyhow!("ROS 2 subscription to {what}: {e:?}"))?;
        spawn(what, dir, node, move || {
            sub.take().map(|m| {
                m.map(|(m, _)| {
                    (
                        super::spool::stamp_ns(&m.header.stamp),
                        super::image::from_compressed(&m),
                    )
                })
            })
        })
    } else {
        let sub = node
            .create_subscription::<Image>(&t, Some(qos))
            .map_err(|e| anyhow!("ROS 2 subscription to {what}: {e:?}"))?;
        spawn(what, dir, node, move || {
            sub.take()
                .map(|m| m.map(|(m, _)| (super::spool::stamp_ns(&m.header.stamp), super::image::from_raw(&m))))
        })
    }
}

type Taken = (u64, std::result::Result<(Vec<u8>, &'static str), String>);

/// The spooling loop: `take` polls the subscription.
fn spawn<E: std::fmt::Debug>(
    topic: String,
    dir: std::path::PathBuf,
    node: Node,
    mut take: impl FnMut() -> std::result::Result<Option<Taken>, E> + Send + 'static,
) -> Result<()> {
    tracing::info!("camera topic {topic}: spooling into {}", dir.display());
    std::thread::Builder::new()
        .name(format!("spool {topic}"))
        .spawn(move || {
            let _node = node;
            loop {
                let spooled = match take() {
                    Ok(Some((stamp, Ok((bytes, ext))))) => super::spool::write(&dir, stamp, ext, &bytes),
                    Ok(Some((stamp, Err(why)))) => super::spool::refusal(&dir, stamp, &format!("{topic}: {why}")),
                    Ok(None) => {
                        std::thread::sleep(std::time::Duration::from_millis(2));
                        continue;
                    }
                    Err(e) => super::spool::refusal(
                        &dir,
                        crate::contract::now_ns(),
                        &format!("{topic}: a message that does not decode ({e:?})"),
                    ),
                };
                if let Err(e) = spooled {
                    tracing::error!("camera topic {topic}: cannot spool into {}: {e}", dir.display());
                    std::thread::sleep(std::time::Duration::from_millis(500));
                }
            }
        })
        .context("cannot start a spooling thread")?;
    Ok(())
}
