//! The network namespaces the DDS participants run in: loopback only, or a veth pair.

use super::*;

/// Two namespaces `TAG-a`, `TAG-b` and a veth pair 10.213.0.1/30 ↔ .2 between them (multicast
/// routed over it, for DDS discovery), deleted when dropped.
pub(crate) struct Netns {
    pub(crate) a: String,
    pub(crate) b: String,
}

pub(crate) fn ip(args: &[&str]) {
    let o = Command::new("ip").args(args).output().expect("ip (iproute2)");
    assert!(
        o.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

impl Netns {
    pub(crate) fn new(tag: &str) -> Self {
        let (a, b) = (format!("{tag}-a"), format!("{tag}-b"));
        let net = Netns {
            a: a.clone(),
            b: b.clone(),
        };
        ip(&["netns", "add", &a]);
        ip(&["netns", "add", &b]);
        let (va, vb) = (format!("{tag}a"), format!("{tag}b"));
        ip(&[
            "link", "add", &va, "netns", &a, "type", "veth", "peer", "name", &vb, "netns", &b,
        ]);
        for (ns, dev, addr) in [(&a, &va, "10.213.0.1/30"), (&b, &vb, "10.213.0.2/30")] {
            ip(&["-n", ns, "addr", "add", addr, "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up", "multicast", "on"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", dev]);
        }
        net
    }
}

pub(crate) fn is_root(tag: &str) -> bool {
    // SAFETY: no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !root {
        vo_testkit::skip(
            &format!("ros2::{tag}"),
            "needs root to make the network namespace DDS stays in",
        );
    }
    root
}

/// `program` run inside namespace `ns`.
pub(crate) fn in_ns(ns: &str, program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", ns]).arg(program);
    c
}

/// A namespace of one test's own with loopback only (multicast routed over it), so DDS
/// discovery and data between the daemon and the peers never leave it. Deleted when dropped.
pub(crate) struct Ns(pub(crate) String);

impl Ns {
    pub(crate) fn new(tag: &str) -> Option<Self> {
        if !is_root(tag) {
            return None;
        }
        let name = format!("vo{}-{tag}", std::process::id() % 100_000);
        ip(&["netns", "add", &name]);
        let ns = Ns(name);
        ip(&["-n", &ns.0, "link", "set", "lo", "up", "multicast", "on"]);
        ip(&["-n", &ns.0, "route", "add", "224.0.0.0/4", "dev", "lo"]);
        Some(ns)
    }
}

impl Drop for Ns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "delete", &self.0]).output();
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for ns in [&self.a, &self.b] {
            let _ = Command::new("ip").args(["netns", "delete", ns]).output();
        }
    }
}
