"""An independent reader for the tests: the `mcap` and `mcap-ros2-support` packages decode
every message of a recording with its ros2msg schema. Prints one JSON line per message
(topic, stamp, frame ids, position, quaternion; for a CompressedImage its format, size and
the mean grey level of each cell of a 4 x 4 grid, decoded by Pillow), then `complete` or, for
a file cut short (kill -9), `cut after N messages`.

Usage: read_mcap.py FILE
"""

import json
import sys

from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory


def image(topic, m):
    """A CompressedImage as the tests compare it: size and 4 x 4 cell means of its grey."""
    import io
    from PIL import Image

    img = Image.open(io.BytesIO(bytes(m.data))).convert("L")
    w, h = img.size
    px = img.load()
    cells = []
    for cy in range(4):
        for cx in range(4):
            xs, ys = range(cx * w // 4, (cx + 1) * w // 4), range(cy * h // 4, (cy + 1) * h // 4)
            cells.append(sum(px[x, y] for y in ys for x in xs) / (len(xs) * len(ys)))
    return {"topic": topic, "stamp_ns": m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
            "frame_id": m.header.frame_id, "format": m.format, "size": [w, h], "cells": cells}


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
                    if hasattr(m, "format"):
                        print(json.dumps(image(ch.topic, m)))
                        n += 1
                        continue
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
