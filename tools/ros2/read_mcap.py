"""An independent reader for the tests: the `mcap` and `mcap-ros2-support` packages decode
every message of a recording with its ros2msg schema. Prints one JSON line per message
(topic, stamp, frame ids, position, quaternion), then `complete` or, for a file cut short
(kill -9), `cut after N messages`.

Usage: read_mcap.py FILE
"""

import json
import sys

from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory


def main():
    schemas, channels, decoders = {}, {}, {}
    factory = DecoderFactory()
    n = 0
    with open(sys.argv[1], "rb") as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message):
                    ch = channels[r.channel_id]
                    dec = decoders.get(ch.id) or factory.decoder_for(ch.message_encoding, schemas[ch.schema_id])
                    decoders[ch.id] = dec
                    m = dec(r.data)
                    if hasattr(m, "transforms"):
                        t = m.transforms[0]
                        h, child, p, q = t.header, t.child_frame_id, t.transform.translation, t.transform.rotation
                    else:
                        h, child, p, q = m.header, m.child_frame_id, m.pose.pose.position, m.pose.pose.orientation
                    print(json.dumps({"topic": ch.topic, "stamp_ns": h.stamp.sec * 1_000_000_000 + h.stamp.nanosec,
                                      "frame_id": h.frame_id, "child_frame_id": child,
                                      "t": [p.x, p.y, p.z], "q": [q.x, q.y, q.z, q.w]}))
                    n += 1
        except Exception as e:  # a file cut short ends in a partial record
            print(f"cut after {n} messages ({type(e).__name__}: {e})")
            return
    print("complete")


if __name__ == "__main__":
    main()
