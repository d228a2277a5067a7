#!/usr/bin/env python3
"""Reads a rerun recording (.rrd) with rerun-sdk's own reader, independently of the Rust
side that wrote it, and prints what each entity holds as JSON:

  {"/world/default/camera": [{"frame": 3, "capture": NS, "static": false,
                              "Transform3D:translation": [[x, y, z]], ...}, ...], ...}

One entry per logged row, sorted by frame. Large binary components (image buffers) are
replaced by their length in bytes. Usage: read_rrd.py FILE.rrd
"""
import json
import sys

import pyarrow as pa

from rerun.experimental import RrdReader

SKIP = {"rerun.controls.RowId", "log_time"}


def plain(v):
    """A JSON-friendly copy: bytes and long numeric buffers become their length."""
    if isinstance(v, (bytes, bytearray)):
        return len(v)
    if isinstance(v, list):
        if len(v) > 64 and all(isinstance(x, int) for x in v):
            return len(v)
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    return v


def column(array):
    """A column as Python values; times (timestamps, durations) as integer nanoseconds."""
    if pa.types.is_timestamp(array.type) or pa.types.is_duration(array.type):
        array = array.cast(pa.int64())
    return array.to_pylist()


def main(path):
    out = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n not in SKIP]
        columns = {n: column(batch.column(n)) for n in names}
        for row in range(batch.num_rows):
            entry = {"static": chunk.is_static}
            for n in names:
                entry[n] = plain(columns[n][row])
            out.setdefault(chunk.entity_path, []).append(entry)
    for rows in out.values():
        rows.sort(key=lambda e: (e.get("frame") is not None, e.get("frame") or 0))
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
