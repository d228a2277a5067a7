use crate::ViewError;
use std::path::PathBuf;

/// Where a view goes: an `.rrd` file (open it later with `rerun FILE.rrd`) or a running
/// viewer (`rerun` listens on 127.0.0.1:9876 by default).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ViewTarget {
    File(PathBuf),
    /// A `rerun+http://HOST:PORT/proxy` URL.
    Connect(String),
}

impl ViewTarget {
    /// From `HOST:PORT` (or a full `rerun+http(s)://…/proxy` URL).
    pub fn connect(addr: &str) -> Result<Self, ViewError> {
        if addr.contains("://") {
            return Ok(Self::Connect(addr.to_owned()));
        }
        let (host, port) = addr
            .rsplit_once(':')
            .ok_or_else(|| ViewError::Address(addr.to_owned()))?;
        if host.is_empty() || port.parse::<u16>().is_err() {
            return Err(ViewError::Address(addr.to_owned()));
        }
        Ok(Self::Connect(format!("rerun+http://{host}:{port}/proxy")))
    }
}

impl std::fmt::Display for ViewTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::File(p) => write!(f, "{}", p.display()),
            Self::Connect(url) => f.write_str(url),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_become_proxy_urls() {
        let t = ViewTarget::connect("127.0.0.1:9876").unwrap();
        assert_eq!(t, ViewTarget::Connect("rerun+http://127.0.0.1:9876/proxy".into()));
        let url = "rerun+https://viewer.example:443/proxy";
        assert_eq!(ViewTarget::connect(url).unwrap(), ViewTarget::Connect(url.into()));
        for bad in ["localhost", ":9876", "host:port", "host:70000"] {
            assert!(matches!(ViewTarget::connect(bad), Err(ViewError::Address(_))), "{bad}");
        }
    }
}
