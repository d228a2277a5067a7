#!/usr/bin/env python3
"""OpenVINO as the peer of the engine: the ONNX graph of deepvo_onnx.py (the same network and
weights from a model directory, no code shared with the Rust engine) compiled by OpenVINO's
CPU plugin with an inference-precision hint (f32, or bf16 where the CPU has bf16 hardware:
AMX or AVX512-BF16), the latency hint and THREADS threads.

  deepvo_openvino.py bench MODEL_DIR THREADS STEPS [REPS]
      For each hint: the CNN on one pair, the CNN over a sequence of STEPS pairs in one call,
      and the whole model (CNN + LSTM) over the sequence; ms per pair (median of REPS).
  deepvo_openvino.py run MODEL_DIR PAIRS.f32 STEPS FEATURES_OUT.f32 POSES_OUT.f32 THREADS HINT
      As deepvo_onnx.py run, compiled with HINT (f32 or bf16): the peer's own accuracy.
"""
import os
import sys
import tempfile
import time

import numpy as np
import openvino as ov

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from deepvo_onnx import build  # noqa: E402


def compiled(model_dir, parts, steps, threads, hint):
    """The graph of `parts` for STEPS pairs (static shapes), compiled with the hint."""
    graph, cfg, feat = build(model_dir, parts=parts)
    core = ov.Core()
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "deepvo.onnx")
        with open(path, "wb") as f:
            f.write(graph.SerializeToString())
        m = core.read_model(path)
        m.reshape({"pairs": [steps, 6, cfg["height"], cfg["width"]]})
        c = core.compile_model(m, "CPU", {
            "INFERENCE_PRECISION_HINT": hint,
            "PERFORMANCE_HINT": "LATENCY",
            "INFERENCE_NUM_THREADS": threads,
        })
    return c, cfg


def pairs(cfg, steps):
    return np.random.default_rng(0).standard_normal((steps, 6, cfg["height"], cfg["width"])).astype(np.float32)


def median_ms(c, x, reps, per):
    req = c.create_infer_request()
    req.infer({"pairs": x})
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        req.infer({"pairs": x})
        ts.append((time.perf_counter() - t0) * 1e3 / per)
    ts.sort()
    return ts[len(ts) // 2], ts[0]


def cmd_bench(model_dir, threads, steps, reps=5):
    caps = ov.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")
    print(f"openvino {ov.__version__}, CPU capabilities {' '.join(caps)}")
    for hint in ("f32", "bf16"):
        if hint == "bf16" and "BF16" not in caps:
            print("ov bf16: skipped, the CPU has no bf16 hardware (OpenVINO's capabilities)")
            continue
        for what, parts, n in (("cnn pair", ("cnn",), 1), ("cnn sequence", ("cnn",), steps),
                               ("model sequence", ("cnn", "lstm"), steps)):
            c, cfg = compiled(model_dir, parts, n, threads, hint)
            med, low = median_ms(c, pairs(cfg, n), reps, n)
            print(f"ov {hint} {what} {cfg['width']}x{cfg['height']} hidden {cfg['hidden']} steps {n} "
                  f"threads {threads}: median {med:.2f} ms per pair (min {low:.2f})")


def cmd_run(model_dir, pairs_path, steps, feat_out, pose_out, threads, hint):
    c, cfg = compiled(model_dir, ("cnn", "lstm"), steps, threads, hint)
    x = np.fromfile(pairs_path, dtype="<f4").reshape(steps, 6, cfg["height"], cfg["width"])
    r = c.create_infer_request().infer({"pairs": x})
    out = {o.get_any_name(): v for o, v in r.items()}
    out["features"].astype("<f4").tofile(feat_out)
    out["poses"].astype("<f4").tofile(pose_out)


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "bench":
        cmd_bench(sys.argv[2], *(int(a) for a in sys.argv[3:]))
    elif len(sys.argv) == 9 and sys.argv[1] == "run":
        cmd_run(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5], sys.argv[6], int(sys.argv[7]), sys.argv[8])
    else:
        sys.exit(__doc__)
