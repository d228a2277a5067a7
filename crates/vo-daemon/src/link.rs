//! Both ends of a lossless link (see [`crate::contract`]), with the ready handshake.

use crate::contract::{FrameHeader, LINK_BUFFER, Link, Names};
use crate::termination::setting_up;
use anyhow::{Context, Result, anyhow};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::fmt::Debug;
use std::time::{Duration, Instant};

pub type Node = iceoryx2::node::Node<ipc::Service>;

/// Where iceoryx2 keeps its files for one daemon and its stages: node and service folders
/// under `root` (inside the daemon's private runtime directory) and shared memory named with
/// this user's prefix, so that users never meet in /tmp/iceoryx2 or /dev/shm.
#[derive(Clone, Debug)]
pub struct Ipc {
    pub root: std::path::PathBuf,
}

impl Ipc {
    fn config(&self) -> Result<Config> {
        let mut cfg = Config::default();
        let mut root = self.root.as_os_str().as_encoded_bytes().to_vec();
        if !root.ends_with(b"/") {
            root.push(b'/');
        }
        let path = iceoryx2::prelude::Path::new(&root).map_err(|e| anyhow!("iceoryx2 root {:?}: {e:?}", self.root))?;
        cfg.global.set_root_path(&path);
        let prefix = crate::runtime::ipc_prefix();
        cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("iceoryx2 prefix {prefix}: {e:?}"))?;
        Ok(cfg)
    }

    /// A node with iceoryx2's own logging quiet (we log through tracing).
    pub fn node(&self, name: &str, handle_signals: bool) -> Result<Node> {
        set_log_level(LogLevel::Error);
        guard_segments()?;
        let node = setting_up(|| self.build_node(name, handle_signals))?;
        guard_segments()?;
        Ok(node)
    }

    fn build_node(&self, name: &str, handle_signals: bool) -> Result<Node> {
        NodeBuilder::new()
            .name(&NodeName::new(name).map_err(|e| anyhow!("node name {name:?}: {e:?}"))?)
            .config(&self.config()?)
            .signal_handling_mode(if handle_signals {
                SignalHandlingMode::HandleTerminationRequests
            } else {
                SignalHandlingMode::Disabled
            })
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("cannot create iceoryx2 node {name}: {e:?}"))
    }

    /// What iceoryx2 has on disk for this user: shared-memory segments with our prefix (less
    /// the global management segment) and the node and service folders. Two snapshots around
    /// a run show what it left behind.
    pub fn footprint(&self) -> std::collections::HashSet<String> {
        fn names(dir: &std::path::Path) -> Vec<String> {
            std::fs::read_dir(dir)
                .map(|r| {
                    r.flatten()
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default()
        }
        let prefix = crate::runtime::ipc_prefix();
        let mut s: std::collections::HashSet<String> = names(std::path::Path::new("/dev/shm"))
            .into_iter()
            .filter(|n| n.starts_with(&prefix) && !n.ends_with(".global_mgmt"))
            .map(|n| format!("shm:{n}"))
            .collect();
        for sub in ["nodes", "services"] {
            s.extend(names(&self.root.join(sub)).into_iter().map(|n| format!("{sub}:{n}")));
        }
        s
    }
}

/// iceoryx2 makes its global management segment open to all (mode 0666), and its name is
/// predictable: another user could plant it or write into it and make every later node of
/// ours fail (`UnableToGenerateUniqueNodeId`). Ours are closed to others; one that is not
/// ours is refused, naming the file.
fn guard_segments() -> Result<()> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let prefix = crate::runtime::ipc_prefix();
    let Ok(rd) = std::fs::read_dir("/dev/shm") else {
        return Ok(());
    };
    for e in rd.flatten() {
        let name = e.file_name();
        let Some(n) = name
            .to_str()
            .filter(|n| n.starts_with(&prefix) && n.ends_with(".global_mgmt"))
        else {
            continue;
        };
        let path = e.path();
        let Ok(m) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if m.file_type().is_symlink() || !m.is_file() || m.uid() != crate::runtime::euid() {
            anyhow::bail!(
                "{}: iceoryx2's management segment for this user is owned by uid {} or not a plain file (planted by another user?): remove it",
                path.display(),
                m.uid()
            );
        }
        if m.mode() & 0o077 != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
                .with_context(|| format!("cannot close {n} to other users"))?;
        }
    }
    Ok(())
}

fn service_name(s: &str) -> Result<ServiceName> {
    ServiceName::new(s).map_err(|e| anyhow!("service name {s:?}: {e:?}"))
}

fn event(node: &Node, name: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
        .open_or_create()
        .map_err(|e| anyhow!("event service {name}: {e:?}"))
}

/// A link's service (also opened by the daemon to see whether a stage's publisher is up).
pub type Service<T> = PortFactory<ipc::Service, [T], FrameHeader>;

/// Publishers connected to a link's service: 1 once its stage is loaded and ready.
pub fn publishers<T: Debug + ZeroCopySend + 'static>(service: &Service<T>) -> usize {
    service.dynamic_config().number_of_publishers()
}

/// Opens (or creates) a link's service with the contract's settings.
pub fn service<T: Debug + ZeroCopySend + 'static>(node: &Node, names: &Names, link: Link) -> Result<Service<T>> {
    setting_up(|| pubsub::<T>(node, &names.link(link)))
}

fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node,
    name: &str,
) -> Result<PortFactory<ipc::Service, [T], FrameHeader>> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[T]>()
        .user_header::<FrameHeader>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(LINK_BUFFER)
        .history_size(0)
        .max_publishers(2)
        .max_subscribers(2)
        .open_or_create()
        .map_err(|e| anyhow!("service {name}: {e:?}"))
}

/// The sending end of a link of `[T]` samples.
pub struct Output<T: Debug + ZeroCopySend + 'static> {
    pub service: PortFactory<ipc::Service, [T], FrameHeader>,
    pub publisher: Publisher<ipc::Service, [T], FrameHeader>,
    wake: Notifier<ipc::Service>,
    ready: Listener<ipc::Service>,
    pub link: String,
}

impl<T: Debug + ZeroCopySend + 'static> Output<T> {
    /// A link carrying up to `max_len` elements per sample.
    pub fn open(node: &Node, names: &Names, link: Link, max_len: usize) -> Result<Self> {
        setting_up(|| Self::make(node, names, link, max_len))
    }

    fn make(node: &Node, names: &Names, link: Link, max_len: usize) -> Result<Self> {
        let service = pubsub::<T>(node, &names.link(link))?;
        // The ready listener exists before the publisher, so no notification can be missed.
        let ready = event(node, &names.ready(link))?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))?;
        let wake = event(node, &names.wake(link))?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))?;
        // Last: the daemon reads a publisher as "ready" and SIGKILLs a ready stage that must
        // stop, which must not land in the middle of making the other ports.
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_len.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| anyhow!("publisher on {}: {e:?}", link.name()))?;
        Ok(Self {
            service,
            publisher,
            wake,
            ready,
            link: link.name().to_owned(),
        })
    }

    /// Blocks until the subscriber says it is connected to this publisher (or `timeout`).
    pub fn wait_ready(&self, node: &Node, timeout: Duration) -> Result<()> {
        let start = Instant::now();
        loop {
            let mut got = false;
            self.ready
                .timed_wait(|_| got = true, Duration::from_millis(50))
                .map_err(|e| anyhow!("waiting for the {} subscriber: {e:?}", self.link))?;
            if got {
                return Ok(());
            }
            if node.wait(Duration::ZERO).is_err() {
                anyhow::bail!("terminated while waiting for the {} subscriber", self.link);
            }
            if start.elapsed() > timeout {
                anyhow::bail!("no subscriber connected to {} within {timeout:?}", self.link);
            }
        }
    }

    /// Wakes the subscriber after a send.
    pub fn notify(&self) {
        let _ = self.wake.notify();
    }
}

/// The receiving end.
pub struct Input<T: Debug + ZeroCopySend + 'static> {
    pub service: PortFactory<ipc::Service, [T], FrameHeader>,
    pub subscriber: Subscriber<ipc::Service, [T], FrameHeader>,
    wake: Listener<ipc::Service>,
    ready: Notifier<ipc::Service>,
    publishers_seen: usize,
    pub link: String,
}

impl<T: Debug + ZeroCopySend + 'static> Input<T> {
    pub fn open(node: &Node, names: &Names, link: Link) -> Result<Self> {
        setting_up(|| Self::make(node, names, link))
    }

    fn make(node: &Node, names: &Names, link: Link) -> Result<Self> {
        let service = pubsub::<T>(node, &names.link(link)).with_context(|| format!("opening {}", link.name()))?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(LINK_BUFFER)
            .create()
            .map_err(|e| anyhow!("subscriber on {}: {e:?}", link.name()))?;
        let wake = event(node, &names.wake(link))?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))?;
        let ready = event(node, &names.ready(link))?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))?;
        Ok(Self {
            service,
            subscriber,
            wake,
            ready,
            publishers_seen: 0,
            link: link.name().to_owned(),
        })
    }

    /// Connects to publishers that appeared since the last call and tells them we are ready.
    pub fn handshake(&mut self) {
        let n = self.service.dynamic_config().number_of_publishers();
        if n != self.publishers_seen {
            let _ = self.subscriber.update_connections();
            if n > self.publishers_seen {
                let _ = self.ready.notify();
            }
            self.publishers_seen = n;
        }
    }

    /// Next sample, waiting up to `timeout` for a wake-up.
    pub fn next(&mut self, timeout: Duration) -> Result<Option<Sample<ipc::Service, [T], FrameHeader>>> {
        self.handshake();
        if let Some(s) = self
            .subscriber
            .receive()
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.link))?
        {
            return Ok(Some(s));
        }
        // A zero timeout must not reach the socket: there it means "block until woken".
        let _ = if timeout.is_zero() {
            self.wake.try_wait(|_| {})
        } else {
            self.wake.timed_wait(|_| {}, timeout)
        };
        self.handshake();
        self.subscriber
            .receive()
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.link))
    }
}
