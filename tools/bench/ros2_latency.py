"""Benchmark (not a test): image in -> odometry out through vo-daemon on ROS 2, against the
folder camera in the same run. Cyclone DDS (Python) is the camera and the odometry listener.

1. Latency at 10 Hz, 608 x 184, hidden 1000: a topic camera (rgb8 `Image`s stamped with the
   wall clock when sent) and a folder camera (PNG files renamed into place, their mtime the
   stamp), each `--ros2-odom`; latency = odometry received - its header stamp (one host,
   one clock). Prints p50 / p99 / max per camera kind.
2. Bandwidth at 1280 x 384 rgb8: images sent as fast as the writer takes them; how many the
   subscription spooled (posed afterwards), and the MB/s that makes.

Usage: ros2_latency.py --bin target/release [--frames 100] [--domain 77]
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "ros2"))
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from msgs import Header, Image, Odometry, Time  # noqa: E402


def rgb_of(png):
    """A PNG's pixels as rgb8 bytes (Pillow, which rerun-sdk brings into the venv)."""
    from PIL import Image as Pil

    im = Pil.open(png).convert("RGB")
    return im.width, im.height, im.tobytes()


def header(ns):
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="camera")


def daemon(bin_dir, args, domain, log):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.Popen([os.path.join(bin_dir, "vo-daemon"), "run", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=open(log, "w"))


def wait_matched(entity, what, timeout=60):
    start = time.time()
    status = entity.get_publication_matched_status if hasattr(entity, "get_publication_matched_status") \
        else entity.get_subscription_matched_status
    while status().current_count == 0:
        if time.time() - start > timeout:
            sys.exit(f"no match for {what}")
        time.sleep(0.05)


def latency_run(kind, a, work, pngs, model, domain):
    dp = DomainParticipant(domain)
    rq = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
    odom = DataReader(dp, Topic(dp, "rt/vo/odom", Odometry), qos=rq)
    out = os.path.join(work, kind)
    os.makedirs(out)
    if kind == "topic":
        cam_args = ["--camera", "front=ros2:/cam/image_raw", "--out-dir", out]
        writer = DataWriter(dp, Topic(dp, "rt/cam/image_raw", Image), qos=rq)
        frames = [rgb_of(p) for p in pngs]
    else:
        cam = os.path.join(out, "cam")
        os.makedirs(cam)
        cam_args = ["--camera-dir", cam, "--out", os.path.join(out, "traj.txt")]
    d = daemon(a.bin, [*cam_args, "--model", model, "--ros2-odom", "/vo/odom", "--exit-after-idle", "6"],
               domain, os.path.join(out, "daemon.log"))
    wait_matched(odom, "the odometry")
    if kind == "topic":
        wait_matched(writer, "the image subscription")
    time.sleep(4)  # the stages load the model
    lat, sent, period = [], 0, 0.1
    nxt = time.time()
    for k, png in enumerate(pngs):
        while time.time() < nxt:
            for m in odom.take(N=100):
                lat.append(time.time_ns() - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
            time.sleep(0.0005)
        nxt += period
        now = time.time_ns()
        if kind == "topic":
            w, h, px = frames[k]
            writer.write(Image(header=header(now), height=h, width=w, encoding="rgb8", is_bigendian=0,
                               step=w * 3, data=px))
        else:
            tmp = os.path.join(cam, f".{k:06}.png")
            shutil.copyfile(png, tmp)
            os.utime(tmp, ns=(now, now))
            os.rename(tmp, os.path.join(cam, f"{k:06}.png"))
        sent += 1
    end = time.time() + 15
    while len(lat) < sent and time.time() < end:
        for m in odom.take(N=100):
            lat.append(time.time_ns() - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
        time.sleep(0.001)
    d.wait(timeout=60)
    lat.sort()
    ms = [v / 1e6 for v in lat]
    p99 = ms[min(len(ms) - 1, int(0.99 * len(ms)))]
    print(f"{kind:6} camera: {len(ms)} of {sent} poses received, image -> odometry "
          f"p50 {statistics.median(ms):.1f} ms, p99 {p99:.1f} ms, max {ms[-1]:.1f} ms", flush=True)
    return statistics.median(ms), p99


def bandwidth_run(a, work, pngs, model, domain):
    dp = DomainParticipant(domain)
    q = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100))
    out = os.path.join(work, "bw")
    os.makedirs(out)
    writer = DataWriter(dp, Topic(dp, "rt/cam/big", Image), qos=q)
    d = daemon(a.bin, ["--camera", "front=ros2:/cam/big", "--out-dir", out, "--model", model,
                       "--exit-after-idle", "8"], domain, os.path.join(out, "daemon.log"))
    wait_matched(writer, "the image subscription")
    time.sleep(4)
    frames = [rgb_of(p) for p in pngs]
    n = 0
    start = time.time()
    for rounds in range(4):
        for w, h, px in frames:
            writer.write(Image(header=header(time.time_ns()), height=h, width=w, encoding="rgb8",
                               is_bigendian=0, step=w * 3, data=px))
            n += 1
    took = time.time() - start
    d.wait(timeout=600)
    traj = os.path.join(out, "front.txt")
    got = sum(1 for _ in open(traj)) if os.path.exists(traj) else 0
    w, h, _ = frames[0]
    mb = got * w * h * 3 / 1e6
    print(f"bandwidth {w} x {h} rgb8: {n} sent in {took:.2f} s ({n / took:.1f}/s), {got} spooled and posed: "
          f"{mb / took:.1f} MB/s sustained", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--domain", type=int, default=77)
    a = ap.parse_args()
    with open("/proc/cpuinfo") as f:
        print(next(l for l in f if l.startswith("model name")).strip())
    work = tempfile.mkdtemp()
    try:
        run = lambda *c: subprocess.run(c, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        model = os.path.join(work, "m")
        run(os.path.join(a.bin, "vo-model"), "init", "--out", model, "--preset", "paper", "--width", "608",
            "--height", "184", "--hidden", "1000", "--seed", "1")
        run(os.path.join(a.bin, "vo-synth"), "--out", os.path.join(work, "s"), "--frames", str(a.frames),
            "--width", "608", "--height", "184", "--seed", "3", "--quiet")
        pngs = sorted(os.path.join(work, "s/image_2", p) for p in os.listdir(os.path.join(work, "s/image_2")))
        t = latency_run("topic", a, work, pngs, model, a.domain)
        f = latency_run("folder", a, work, pngs, model, a.domain + 1)
        print(f"RATIO topic / folder: p50 {t[0] / f[0]:.2f}, p99 {t[1] / f[1]:.2f}")
        run(os.path.join(a.bin, "vo-synth"), "--out", os.path.join(work, "b"), "--frames", "30",
            "--width", "1280", "--height", "384", "--seed", "5", "--quiet")
        big = sorted(os.path.join(work, "b/image_2", p) for p in os.listdir(os.path.join(work, "b/image_2")))
        bandwidth_run(a, work, big, model, a.domain + 2)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
