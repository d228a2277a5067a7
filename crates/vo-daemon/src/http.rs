//! The `/metrics` endpoint: plain threads, one per connection (at most [`MAX_CLIENTS`] at
//! once), each request read within [`REQUEST_DEADLINE`] however slowly its bytes come, so a
//! client trickling a byte at a time or a crowd of idle connections cannot block the others.

use crate::metrics::Metrics;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Connections answered at once; more are closed at once.
const MAX_CLIENTS: usize = 64;
/// The whole request head must arrive within this.
const REQUEST_DEADLINE: Duration = Duration::from_secs(2);

/// Binds `addr` and answers `GET /metrics`; returns the bound address (port 0 picks one).
pub fn serve(addr: SocketAddr, metrics: Arc<Metrics>) -> anyhow::Result<SocketAddr> {
    use anyhow::Context;
    let listener = TcpListener::bind(addr).with_context(|| format!("cannot listen on {addr} for --metrics"))?;
    let bound = listener.local_addr()?;
    if !bound.ip().is_loopback() {
        tracing::warn!("metrics served on {bound}, reachable from other machines");
    }
    let busy = Arc::new(AtomicUsize::new(0));
    std::thread::Builder::new()
        .name("metrics".into())
        .spawn(move || {
            for conn in listener.incoming().flatten() {
                if busy.fetch_add(1, Ordering::SeqCst) >= MAX_CLIENTS {
                    busy.fetch_sub(1, Ordering::SeqCst);
                    continue; // dropped: closed
                }
                let (m, b) = (metrics.clone(), busy.clone());
                let spawned = std::thread::Builder::new()
                    .name("metrics-client".into())
                    .spawn(move || {
                        if let Err(e) = answer(conn, &m) {
                            tracing::debug!("metrics request: {e}");
                        }
                        b.fetch_sub(1, Ordering::SeqCst);
                    });
                if spawned.is_err() {
                    busy.fetch_sub(1, Ordering::SeqCst);
                }
            }
        })
        .context("cannot start the metrics thread")?;
    tracing::info!("metrics at http://{bound}/metrics");
    Ok(bound)
}

/// A socket read that gives up at a deadline, however the bytes are spread out.
struct Deadline {
    conn: TcpStream,
    until: Instant,
}

impl Read for Deadline {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let left = self.until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(std::io::Error::new(std::io::ErrorKind::TimedOut, "request too slow"));
        }
        self.conn.set_read_timeout(Some(left))?;
        self.conn.read(buf)
    }
}

/// One request: `GET /metrics` gets the text, anything else a 404.
fn answer(conn: TcpStream, metrics: &Metrics) -> std::io::Result<()> {
    conn.set_write_timeout(Some(Duration::from_secs(5)))?;
    let mut reader = BufReader::new(Deadline {
        conn: conn.try_clone()?,
        until: Instant::now() + REQUEST_DEADLINE,
    });
    let mut line = String::new();
    reader.by_ref().take(8192).read_line(&mut line)?;
    // The rest of the request head (headers up to the empty line) is read and ignored; a
    // client that keeps sending header lines is cut off after 100.
    let mut header = String::new();
    for _ in 0..100 {
        if reader.by_ref().take(8192).read_line(&mut header)? <= 2 {
            break;
        }
        header.clear();
    }
    let path = line.split_whitespace().nth(1).unwrap_or("");
    let (status, kind, body) = if line.starts_with("GET ") && (path == "/metrics" || path.starts_with("/metrics?")) {
        (
            "200 OK",
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
            metrics.text(),
        )
    } else {
        (
            "404 Not Found",
            "text/plain; charset=utf-8",
            "only GET /metrics is served\n".to_owned(),
        )
    };
    let mut conn = conn;
    write!(
        conn,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )?;
    conn.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 20 idle connections and one client trickling a byte every 400 ms: a plain GET is
    /// still answered (before, one thread read each request in turn with a 5 s timeout per
    /// read, and the trickler kept it ≥ 29 s).
    #[test]
    fn slow_and_idle_clients_do_not_block_a_get() {
        let m = Metrics::new(&["front".into()]);
        let addr = serve("127.0.0.1:0".parse().unwrap(), m).unwrap();
        let idle: Vec<TcpStream> = (0..20).map(|_| TcpStream::connect(addr).unwrap()).collect();
        let trickler = std::thread::spawn(move || {
            let mut c = TcpStream::connect(addr).unwrap();
            for b in b"GET /metrics HTTP/1.1\r\n" {
                if c.write_all(&[*b]).is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(400));
            }
        });
        std::thread::sleep(Duration::from_millis(200));
        let mut c = TcpStream::connect(addr).unwrap();
        c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        c.write_all(b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut got = String::new();
        c.read_to_string(&mut got).unwrap();
        assert!(got.starts_with("HTTP/1.1 200 OK"), "{got}");
        drop(idle);
        trickler.join().unwrap();
    }
}
