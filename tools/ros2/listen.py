"""An independent ROS 2 peer for the tests: Eclipse Cyclone DDS (the DDS ROS 2 ships as
rmw_cyclonedds) subscribing to our odometry and TF with ROS 2's naming (topic `rt/...`, type
`nav_msgs::msg::dds_::Odometry_`), no ROS installation. Prints `matched` once every reader
has met a publisher, then writes one JSON line per message received to --out, and exits once
--count odometry messages (and as many TF messages with --tf) arrived, or after --timeout.

Usage: listen.py --odom-topic /vo/odom [--tf] --count N --out FILE [--timeout S] [--domain D]
"""

import argparse
import json
import sys
import time
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from msgs import Odometry, TFMessage


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--odom-topic", required=True)
    ap.add_argument("--tf", action="store_true")
    ap.add_argument("--count", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--domain", type=int, default=0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
    readers = [("odom", DataReader(dp, Topic(dp, "rt" + a.odom_topic, Odometry), qos=qos))]
    if a.tf:
        readers.append(("tf", DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=qos)))
    start = time.time()
    while any(r.get_subscription_matched_status().current_count == 0 for _, r in readers):
        if time.time() - start > a.timeout:
            sys.exit("no publisher matched")
        time.sleep(0.05)
    print("matched", flush=True)
    got = {"odom": 0, "tf": 0}
    want = {"odom": a.count, "tf": a.count if a.tf else 0}
    with open(a.out, "w") as out:
        while any(got[k] < want[k] for k in got) and time.time() - start < a.timeout:
            for kind, r in readers:
                for m in r.take(N=100):
                    got[kind] += 1
                    if kind == "odom":
                        p, q = m.pose.pose.position, m.pose.pose.orientation
                        rec = {"kind": "odom", "stamp_ns": stamp(m.header), "frame_id": m.header.frame_id,
                               "child_frame_id": m.child_frame_id, "t": [p.x, p.y, p.z],
                               "q": [q.x, q.y, q.z, q.w], "cov0": m.pose.covariance[0],
                               "lin": [m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]}
                    else:
                        for t in m.transforms:
                            v, q = t.transform.translation, t.transform.rotation
                            rec = {"kind": "tf", "stamp_ns": stamp(t.header), "frame_id": t.header.frame_id,
                                   "child_frame_id": t.child_frame_id, "t": [v.x, v.y, v.z],
                                   "q": [q.x, q.y, q.z, q.w]}
                    out.write(json.dumps(rec) + "\n")
                    out.flush()
            time.sleep(0.01)
    print(f"received {got['odom']} odometry, {got['tf']} tf", flush=True)


if __name__ == "__main__":
    main()
