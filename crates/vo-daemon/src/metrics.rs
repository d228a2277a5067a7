//! Metrics for operators: Prometheus/OpenMetrics text at `http://ADDR/metrics`
//! (`vo-daemon run --metrics 127.0.0.1:9464`), from the same events the log and the status
//! file come from. The listener is a plain thread answering one request per connection; a
//! scrape never touches the pipeline's threads beyond reading atomics.

use crate::contract::{ErrorKind, Stage};
use crate::records::PoseEvent;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;
use std::net::SocketAddr;
use std::sync::Arc;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct CameraLabel {
    camera: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct ErrorLabels {
    camera: String,
    kind: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StageLabel {
    stage: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct SwapLabels {
    stage: String,
    outcome: String,
}

type Histograms<L> = Family<L, Histogram, fn() -> Histogram>;

/// Seconds from 1 ms to ≈ 16 s, doubling.
fn seconds() -> Histogram {
    Histogram::new(exponential_buckets(0.001, 2.0, 15))
}

/// The daemon's metrics (cheap to update; always kept, served only with `--metrics`).
pub struct Metrics {
    registry: Registry,
    frames: Family<CameraLabel, Counter>,
    errors: Family<ErrorLabels, Counter>,
    latency: Histograms<CameraLabel>,
    stage: Histograms<StageLabel>,
    backlog: Family<CameraLabel, Gauge>,
    restarts: Counter,
    swaps: Family<SwapLabels, Counter>,
}

impl Metrics {
    /// Every camera's series exist from the start (at 0), so a dashboard sees them before the
    /// first frame.
    pub fn new(cameras: &[String]) -> Arc<Self> {
        let mut m = Metrics {
            registry: Registry::with_prefix("deepvo"),
            frames: Family::default(),
            errors: Family::default(),
            latency: Family::new_with_constructor(seconds),
            stage: Family::new_with_constructor(seconds),
            backlog: Family::default(),
            restarts: Counter::default(),
            swaps: Family::default(),
        };
        let r = &mut m.registry;
        r.register("frames", "Poses written", m.frames.clone());
        r.register("errors", "Files that gave no pose, by kind", m.errors.clone());
        r.register(
            "latency_seconds",
            "From decode seeing the complete file to its pose written",
            m.latency.clone(),
        );
        r.register("stage_seconds", "Time each stage spent on a frame", m.stage.clone());
        r.register(
            "backlog_files",
            "Files in the camera folder not posed yet",
            m.backlog.clone(),
        );
        r.register("restarts", "Stage restarts after a crash", m.restarts.clone());
        r.register(
            "swaps",
            "Implementation swaps by outcome (done, failed, refused)",
            m.swaps.clone(),
        );
        for c in cameras {
            let camera = CameraLabel { camera: c.clone() };
            m.frames.get_or_create(&camera).inc_by(0);
            m.backlog.get_or_create(&camera).set(0);
            for k in ErrorKind::ALL {
                m.errors
                    .get_or_create(&ErrorLabels {
                        camera: c.clone(),
                        kind: k.name().into(),
                    })
                    .inc_by(0);
            }
        }
        Arc::new(m)
    }

    pub fn pose(&self, camera: &str, p: &PoseEvent) {
        let camera = CameraLabel {
            camera: camera.to_owned(),
        };
        self.frames.get_or_create(&camera).inc();
        self.latency.get_or_create(&camera).observe(p.latency_ms * 1e-3);
        for (s, ms) in [
            (Stage::Decode, p.decode_ms),
            (Stage::Cnn, p.cnn_ms),
            (Stage::Lstm, p.lstm_ms),
        ] {
            self.stage
                .get_or_create(&StageLabel { stage: s.to_string() })
                .observe(ms * 1e-3);
        }
    }

    /// `kind`: an [`ErrorKind::name`] (or `unknown` from a stage that did not say).
    pub fn error(&self, camera: &str, kind: &str) {
        self.errors
            .get_or_create(&ErrorLabels {
                camera: camera.to_owned(),
                kind: kind.to_owned(),
            })
            .inc();
    }

    pub fn backlog(&self, camera: &str, files: u64) {
        self.backlog
            .get_or_create(&CameraLabel {
                camera: camera.to_owned(),
            })
            .set(files as i64);
    }

    pub fn restart(&self) {
        self.restarts.inc();
    }

    /// A swap's outcome; `stage` is none for a request that could not be read.
    pub fn swap(&self, stage: Option<Stage>, outcome: &str) {
        self.swaps
            .get_or_create(&SwapLabels {
                stage: stage.map_or_else(|| "unknown".to_owned(), |s| s.to_string()),
                outcome: outcome.to_owned(),
            })
            .inc();
    }

    /// The OpenMetrics text of every series.
    pub fn text(&self) -> String {
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry).expect("writing to a String");
        out
    }
}

/// `PORT` alone means 127.0.0.1:PORT: loopback unless an address is given.
pub fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    s.parse::<SocketAddr>()
        .map_err(|e| format!("{s:?}: not PORT or ADDRESS:PORT ({e})"))
}

pub use crate::http::serve;

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::net::TcpStream;

    #[test]
    fn counts_reach_the_text_and_the_endpoint() {
        let m = Metrics::new(&["front".into()]);
        let p = PoseEvent {
            decode_ms: 2.0,
            cnn_ms: 50.0,
            lstm_ms: 20.0,
            lstm_batch: 1,
            latency_ms: 80.0,
            written_ns: 0,
            decode_impl: String::new(),
            cnn_impl: String::new(),
            lstm_impl: String::new(),
        };
        m.pose("front", &p);
        m.pose("front", &p);
        m.error("front", ErrorKind::Unreadable.name());
        m.swap(Some(Stage::Cnn), "done");
        let text = m.text();
        assert!(text.contains(r#"deepvo_frames_total{camera="front"} 2"#), "{text}");
        assert!(
            text.contains(r#"deepvo_errors_total{camera="front",kind="unreadable"} 1"#),
            "{text}"
        );
        assert!(
            text.contains(r#"deepvo_errors_total{camera="front",kind="out_of_order"} 0"#),
            "{text}"
        );
        assert!(text.contains(r#"deepvo_stage_seconds_count{stage="cnn"} 2"#), "{text}");
        assert!(
            text.contains(r#"deepvo_swaps_total{stage="cnn",outcome="done"} 1"#),
            "{text}"
        );
        let addr = serve(parse_addr("0").unwrap(), m).unwrap();
        assert!(addr.ip().is_loopback());
        let get = |path: &str| {
            let mut c = TcpStream::connect(addr).unwrap();
            write!(c, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
            let mut s = String::new();
            c.read_to_string(&mut s).unwrap();
            s
        };
        let ok = get("/metrics");
        assert!(
            ok.starts_with("HTTP/1.1 200") && ok.contains("deepvo_frames_total"),
            "{ok}"
        );
        assert!(get("/other").starts_with("HTTP/1.1 404"));
        assert_eq!(parse_addr("9464").unwrap().to_string(), "127.0.0.1:9464");
        assert!(parse_addr("nonsense").is_err());
    }
}
