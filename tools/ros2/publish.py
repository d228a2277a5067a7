"""An independent ROS 2 camera for the tests: Eclipse Cyclone DDS from Python publishes
sensor_msgs/msg/Image (or CompressedImage) with ROS 2's naming, one message per input file,
stamped START_NS + k * PERIOD_NS, after a subscriber matched. With --bad K, message K is
sent broken first (raw: 10 bytes short of its size; compressed: format tiff), with the stamp between frames K-1 and K.

Usage: publish.py --topic /cam/image_raw --files F0 F1 ... --width W --height H
                  [--compressed png|jpeg] [--bad K] [--rate HZ] [--domain D]
Raw files hold rgb8 pixels; with --compressed they are the PNG/JPEG files themselves.
"""

import argparse
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from msgs import CompressedImage, Header, Image, Time

START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000


def header(ns):
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="camera")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--topic", required=True)
    ap.add_argument("--files", nargs="+", required=True)
    ap.add_argument("--width", type=int, required=True)
    ap.add_argument("--height", type=int, required=True)
    ap.add_argument("--compressed")
    ap.add_argument("--bad", type=int)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    kind = CompressedImage if a.compressed else Image
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100))
    w = DataWriter(dp, Topic(dp, "rt" + a.topic, kind), qos=qos)
    start = time.time()
    while w.get_publication_matched_status().current_count == 0:
        if time.time() - start > a.timeout:
            sys.exit("no subscriber matched")
        time.sleep(0.05)
    time.sleep(0.5)
    for k, path in enumerate(a.files):
        data = open(path, "rb").read()
        if a.bad is not None and k == a.bad:
            h = header(START_NS + k * PERIOD_NS - PERIOD_NS // 2)
            if a.compressed:
                w.write(CompressedImage(header=h, format="tiff", data=b"x"))
            else:
                w.write(Image(header=h, height=a.height, width=a.width, encoding="rgb8", is_bigendian=0,
                              step=a.width * 3, data=b"\0" * (a.width * a.height * 3 - 10)))
            time.sleep(1.0 / a.rate)
        h = header(START_NS + k * PERIOD_NS)
        if a.compressed:
            w.write(CompressedImage(header=h, format=a.compressed, data=data))
        else:
            w.write(Image(header=h, height=a.height, width=a.width, encoding="rgb8", is_bigendian=0,
                          step=a.width * 3, data=data))
        time.sleep(1.0 / a.rate)
    time.sleep(1.0)
    print(f"published {len(a.files)}", flush=True)


if __name__ == "__main__":
    main()
