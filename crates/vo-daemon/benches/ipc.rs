//! IPC cost per frame: handing a 6 x 184 x 608 f32 tensor (2.7 MB) to another process over our
//! iceoryx2 link (zero copy: the subscriber reads the publisher's shared memory) against copying
//! the same bytes through a Unix socket. `cargo bench -p vo-daemon --bench ipc [-- FRAMES]`.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::{Command, Stdio};
use std::time::Duration;
use vo_daemon::contract::{FrameHeader, Link, Names, now_ns};
use vo_daemon::link::{self, Input, Output};

const LEN: usize = 6 * 184 * 608;

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[v.len() / 2], v[(v.len() - 1) * 99 / 100])
}

fn main() {
    let frames: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(200);
    match std::env::var("VO_IPC_ROLE").as_deref() {
        Ok("iox-sub") => iox_sub(frames),
        Ok("sock-sub") => sock_sub(frames),
        _ => {
            let (ip50, ip99) = iox_pub(frames);
            let (sp50, sp99) = sock_pub(frames);
            println!(
                "handoff of {:.1} MB, {frames} frames, p50 / p99:",
                (LEN * 4) as f64 / 1e6
            );
            println!("  iceoryx2 link (loan, send, wake, receive): {ip50:8.1} / {ip99:8.1} us");
            println!("  Unix socket (write, read all bytes):       {sp50:8.1} / {sp99:8.1} us");
            println!("  ratio socket / iceoryx2 (p50):             {:8.1} x", sp50 / ip50);
        }
    }
}

fn child(role: &str, frames: usize, id: &str) -> std::process::Child {
    Command::new(std::env::current_exe().unwrap())
        .arg(frames.to_string())
        .env("VO_IPC_ROLE", role)
        .env("VO_IPC_ID", id)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

/// This user's iceoryx2 folder, as the daemon uses it.
fn ipc() -> link::Ipc {
    link::Ipc {
        root: vo_daemon::runtime::RuntimeDir::open().unwrap().ipc_root(),
    }
}

fn read_result(c: std::process::Child) -> (f64, f64) {
    let out = c.wait_with_output().unwrap();
    let v: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.parse().ok())
        .collect();
    stats(v)
}

fn iox_pub(frames: usize) -> (f64, f64) {
    let id = format!("ipcbench{}", std::process::id());
    let names = Names::new(&id);
    let node = ipc().node("ipc-pub", false).unwrap();
    let out = Output::<f32>::open(&node, &names, Link::Frames, LEN).unwrap();
    let sub = child("iox-sub", frames, &id);
    out.wait_ready(&node, Duration::from_secs(30)).unwrap();
    for i in 0..frames {
        let mut s = out.publisher.loan_slice(LEN).unwrap();
        s.payload_mut()[i % LEN] = i as f32;
        *s.user_header_mut() = FrameHeader {
            frame: i as u64,
            capture_ns: now_ns(),
            ..Default::default()
        };
        s.send().unwrap();
        out.notify();
        std::thread::sleep(Duration::from_millis(2));
    }
    read_result(sub)
}

fn iox_sub(frames: usize) {
    let names = Names::new(&std::env::var("VO_IPC_ID").unwrap());
    let node = ipc().node("ipc-sub", false).unwrap();
    let mut input = Input::<f32>::open(&node, &names, Link::Frames).unwrap();
    let mut got = 0;
    let mut out = String::new();
    while got < frames {
        if let Some(s) = input.next(Duration::from_millis(100)).unwrap() {
            let t = now_ns();
            let h = *s.user_header();
            assert_eq!(s.payload()[h.frame as usize % LEN], h.frame as f32);
            out.push_str(&format!("{}\n", (t - h.capture_ns) as f64 / 1e3));
            got += 1;
        }
    }
    print!("{out}");
}

fn sock_pub(frames: usize) -> (f64, f64) {
    let path = std::env::temp_dir().join(format!("vo-ipc-bench-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let l = UnixListener::bind(&path).unwrap();
    let sub = child("sock-sub", frames, path.to_str().unwrap());
    let (mut s, _) = l.accept().unwrap();
    let payload = vec![0u8; LEN * 4];
    for _ in 0..frames {
        s.write_all(&now_ns().to_le_bytes()).unwrap();
        s.write_all(&payload).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let r = read_result(sub);
    let _ = std::fs::remove_file(&path);
    r
}

fn sock_sub(frames: usize) {
    let mut s = UnixStream::connect(std::env::var("VO_IPC_ID").unwrap()).unwrap();
    let mut buf = vec![0u8; LEN * 4];
    let mut out = String::new();
    for _ in 0..frames {
        let mut ts = [0u8; 8];
        s.read_exact(&mut ts).unwrap();
        s.read_exact(&mut buf).unwrap();
        out.push_str(&format!("{}\n", (now_ns() - u64::from_le_bytes(ts)) as f64 / 1e3));
    }
    print!("{out}");
}
