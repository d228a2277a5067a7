//! `vo-daemon run --metrics`: `/metrics` scraped while frames stream in; the frame counter
//! against the poses written at each scrape (every written row was counted, at most the frame
//! being written is counted ahead), errors by kind, stage histograms and the backlog at the end.

mod common;

use common::*;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

fn scrape(port: u16) -> Option<String> {
    let mut c = std::net::TcpStream::connect(("127.0.0.1", port)).ok()?;
    write!(c, "GET /metrics HTTP/1.1\r\nHost: localhost\r\n\r\n").ok()?;
    let mut s = String::new();
    c.read_to_string(&mut s).ok()?;
    assert!(s.starts_with("HTTP/1.1 200"), "{s}");
    Some(s)
}

/// The value of the series whose name and labels are exactly `series`.
fn value(text: &str, series: &str) -> f64 {
    text.lines()
        .find_map(|l| {
            l.strip_prefix(series)?
                .strip_prefix(' ')?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no series {series} in:\n{text}"))
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn the_frame_counter_follows_the_poses_written() {
    let d = tempfile::tempdir().unwrap();
    let model = model(d.path(), 64, 128, 16, 3);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let dr = drive(128, 64, 16, 8);
    let out = d.path().join("traj.txt");
    let port = free_port();
    let child = daemon(&cam, &model, &out, 3.0, &["--metrics", &port.to_string()])
        .spawn()
        .unwrap();
    // Frames arrive while the daemon runs, one of them corrupt.
    let mut buf = Vec::new();
    let mut scrapes = 0;
    for k in 0..dr.len() {
        let name = cam.join(vo_synth::frame_name(k));
        if k == 5 {
            std::fs::write(&name, b"\x89PNG\r\n\x1a\n not really").unwrap();
        } else {
            dr.write_png(k, &name, &mut buf).unwrap();
        }
        std::thread::sleep(Duration::from_millis(120));
        let before = lines(&out);
        if let Some(text) = scrape(port) {
            let after = lines(&out);
            let frames = value(&text, r#"deepvo_frames_total{camera="default"}"#) as usize;
            assert!(
                before <= frames && frames <= after + 1,
                "rows {before}..{after}, counter {frames}"
            );
            scrapes += 1;
        }
    }
    assert!(scrapes >= 10, "only {scrapes} scrapes answered while frames streamed");
    // After the last pose, before the idle exit: everything counted exactly.
    let start = Instant::now();
    while lines(&out) < dr.len() - 1 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1200));
    let text = scrape(port).expect("the daemon is still up");
    let written = lines(&out);
    assert_eq!(written, dr.len() - 1);
    assert_eq!(
        value(&text, r#"deepvo_frames_total{camera="default"}"#) as usize,
        written
    );
    assert_eq!(
        value(&text, r#"deepvo_errors_total{camera="default",kind="unreadable"}"#),
        1.0
    );
    assert_eq!(
        value(&text, r#"deepvo_errors_total{camera="default",kind="out_of_order"}"#),
        0.0
    );
    for stage in ["decode", "cnn", "lstm"] {
        let n = value(&text, &format!(r#"deepvo_stage_seconds_count{{stage="{stage}"}}"#));
        assert_eq!(n as usize, written, "{stage}");
    }
    assert_eq!(
        value(&text, r#"deepvo_latency_seconds_count{camera="default"}"#) as usize,
        written
    );
    assert_eq!(value(&text, r#"deepvo_backlog_files{camera="default"}"#), 0.0);
    assert_eq!(value(&text, "deepvo_restarts_total"), 0.0);
    let o = finish(child, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        events(&out)
            .iter()
            .any(|e| matches!(&e.what, vo_daemon::records::Event::Error { kind, .. } if kind == "unreadable")),
        "the event log names the error's kind"
    );
}
