#!/usr/bin/env python3
"""Independent oracle for the DeepVO engine: builds the network from a model directory
(config.json + model.safetensors, DeepVO-pytorch state-dict names) as an ONNX graph and runs it
with onnxruntime. Nothing here shares code with the Rust engine.

  deepvo_onnx.py run   MODEL_DIR PAIRS.f32 STEPS FEATURES_OUT.f32 POSES_OUT.f32 [THREADS]
      PAIRS.f32: STEPS x 6 x H x W little-endian f32. Writes conv6 features (STEPS x F) and the
      6-vectors (STEPS x 6), LSTM state carried over the steps from zero.
  deepvo_onnx.py bench MODEL_DIR THREADS [REPS]
      Prints onnxruntime's CNN ms per frame pair and LSTM ms per step (median of REPS).
  deepvo_onnx.py lstm-bench MODEL_DIR THREADS STEPS [REPS]
      The LSTM alone (a model directory may hold only rnn.* and linear.*) over STEPS frames in
      one call; prints ms per step (median of REPS).
  deepvo_onnx.py seq-bench MODEL_DIR THREADS STEPS [REPS]
      The whole network over a recorded sequence of STEPS pairs in one call (CNN batched over
      the pairs, the LSTM as one sequence op); prints ms per pair (median of REPS).
"""
import json
import os
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from safetensors.numpy import load_file

LAYERS = [  # name, kernel, stride, pad, cout (paper Table I)
    ("1", 7, 2, 3, 64), ("2", 5, 2, 2, 128), ("3", 5, 2, 2, 256), ("3_1", 3, 1, 1, 256),
    ("4", 3, 2, 1, 512), ("4_1", 3, 1, 1, 512), ("5", 3, 2, 1, 512), ("5_1", 3, 1, 1, 512),
    ("6", 3, 2, 1, 1024),
]


def out_size(n, k, s, p):
    return (n + 2 * p - k) // s + 1


def pytorch_to_onnx_gates(w, hidden):
    """PyTorch orders LSTM gates i, f, g, o; ONNX wants i, o, f, c."""
    i, f, g, o = (w[k * hidden:(k + 1) * hidden] for k in range(4))
    return np.concatenate([i, o, f, g], axis=0)


def build(model_dir, parts=("cnn", "lstm")):
    cfg = json.load(open(os.path.join(model_dir, "config.json")))
    t = load_file(os.path.join(model_dir, "model.safetensors"))
    t = {k: v.astype(np.float32) for k, v in t.items() if not k.endswith("num_batches_tracked")}
    h, w, hidden, layers = cfg["height"], cfg["width"], cfg["hidden"], cfg.get("layers", 2)
    eps, slope = cfg.get("bn_eps", 1e-5), cfg.get("leaky_slope", 0.1)
    nodes, inits, outputs = [], [], []

    def init(name, arr):
        inits.append(numpy_helper.from_array(np.ascontiguousarray(arr, dtype=np.float32), name))
        return name

    hh, ww = h, w
    for n, k, s, p, cout in LAYERS:
        hh, ww = out_size(hh, k, s, p), out_size(ww, k, s, p)
    # Narrower models ("channels" in config.json) keep Table I's kernels, strides and names.
    # An LSTM alone (the LSTM bench writes no CNN) takes its input size from its weights.
    feat = t["conv6.0.weight"].shape[0] * hh * ww if "cnn" in parts else t["rnn.weight_ih_l0"].shape[1]
    inputs = []
    if "cnn" in parts:
        inputs.append(helper.make_tensor_value_info("pairs", TensorProto.FLOAT, ["T", 6, h, w]))
        x = "pairs"
        for idx, (n, k, s, p, cout) in enumerate(LAYERS):
            wname = init(f"conv{n}.w", t[f"conv{n}.0.weight"])
            conv_in = [x, wname]
            if cfg["preset"] == "paper":
                conv_in.append(init(f"conv{n}.b", t[f"conv{n}.0.bias"]))
            y = f"c{n}"
            nodes.append(helper.make_node("Conv", conv_in, [y], kernel_shape=[k, k], strides=[s, s], pads=[p, p, p, p]))
            if cfg["preset"] == "paper":
                if idx + 1 < len(LAYERS):
                    nodes.append(helper.make_node("Relu", [y], [y + "a"]))
                    y += "a"
            else:
                bn = [y] + [init(f"conv{n}.bn.{q}", t[f"conv{n}.1.{q}"]) for q in ("weight", "bias", "running_mean", "running_var")]
                nodes.append(helper.make_node("BatchNormalization", bn, [y + "n"], epsilon=eps))
                nodes.append(helper.make_node("LeakyRelu", [y + "n"], [y + "a"], alpha=slope))
                y += "a"
            x = y
        inits.append(numpy_helper.from_array(np.array([-1, feat], dtype=np.int64), "shape_tf"))
        nodes.append(helper.make_node("Reshape", [x, "shape_tf"], ["features"]))
        outputs.append(helper.make_tensor_value_info("features", TensorProto.FLOAT, ["T", feat]))
        seq_in = "features"
    else:
        inputs.append(helper.make_tensor_value_info("features", TensorProto.FLOAT, ["T", feat]))
        seq_in = "features"
    if "lstm" in parts:
        inits.append(numpy_helper.from_array(np.array([-1, 1, feat], dtype=np.int64), "shape_t1f"))
        nodes.append(helper.make_node("Reshape", [seq_in, "shape_t1f"], ["x0"]))
        x = "x0"
        for l in range(layers):
            W = pytorch_to_onnx_gates(t[f"rnn.weight_ih_l{l}"], hidden)[None]
            R = pytorch_to_onnx_gates(t[f"rnn.weight_hh_l{l}"], hidden)[None]
            B = np.concatenate([pytorch_to_onnx_gates(t[f"rnn.bias_ih_l{l}"], hidden),
                                pytorch_to_onnx_gates(t[f"rnn.bias_hh_l{l}"], hidden)])[None]
            lstm_in = [x, init(f"W{l}", W), init(f"R{l}", R), init(f"B{l}", B)]
            nodes.append(helper.make_node("LSTM", lstm_in, [f"y{l}"], hidden_size=hidden))
            inits.append(numpy_helper.from_array(np.array([1], dtype=np.int64), f"ax{l}"))
            nodes.append(helper.make_node("Squeeze", [f"y{l}", f"ax{l}"], [f"x{l + 1}"]))
            x = f"x{l + 1}"
        inits.append(numpy_helper.from_array(np.array([-1, hidden], dtype=np.int64), "shape_th"))
        nodes.append(helper.make_node("Reshape", [x, "shape_th"], ["hseq"]))
        nodes.append(helper.make_node("Gemm", ["hseq", init("lin.w", t["linear.weight"]), init("lin.b", t["linear.bias"])],
                                      ["poses"], transB=1))
        outputs.append(helper.make_tensor_value_info("poses", TensorProto.FLOAT, ["T", 6]))
    graph = helper.make_graph(nodes, "deepvo", inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    return model, cfg, feat


def session(model, threads):
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])


def cmd_run(model_dir, pairs_path, steps, feat_out, pose_out, threads=2):
    model, cfg, feat = build(model_dir)
    h, w = cfg["height"], cfg["width"]
    pairs = np.fromfile(pairs_path, dtype="<f4").reshape(steps, 6, h, w)
    f, p = session(model, threads).run(["features", "poses"], {"pairs": pairs})
    f.astype("<f4").tofile(feat_out)
    p.astype("<f4").tofile(pose_out)


def timings(s, feeds, reps, warmup, per=1):
    """Sorted ms of `reps` session calls after `warmup` untimed ones, each divided by `per`."""
    for _ in range(warmup):
        s.run(None, feeds)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        s.run(None, feeds)
        ts.append((time.perf_counter() - t0) * 1e3 / per)
    return sorted(ts)


def cmd_bench(model_dir, threads, reps=10):
    cnn, cfg, feat = build(model_dir, parts=("cnn",))
    s = session(cnn, threads)
    x = np.random.default_rng(0).standard_normal((1, 6, cfg["height"], cfg["width"])).astype(np.float32)
    ts = timings(s, {"pairs": x}, reps, 2)
    print(f"ort encoder {cfg['width']}x{cfg['height']} threads {threads}: median {ts[len(ts) // 2]:.2f} ms (min {ts[0]:.2f})")
    del s, cnn
    lstm, _, _ = build(model_dir, parts=("lstm",))
    s = session(lstm, threads)
    f = np.random.default_rng(1).standard_normal((1, feat)).astype(np.float32)
    ts = timings(s, {"features": f}, reps, 2)
    print(f"ort lstm step in {feat} hidden {cfg['hidden']} threads {threads}: median {ts[len(ts) // 2]:.2f} ms (min {ts[0]:.2f})")


def cmd_lstm_bench(model_dir, threads, steps, reps=10):
    lstm, cfg, feat = build(model_dir, parts=("lstm",))
    s = session(lstm, threads)
    f = np.random.default_rng(1).standard_normal((steps, feat)).astype(np.float32)
    ts = timings(s, {"features": f}, reps, 2, steps)
    print(f"ort lstm in {feat} hidden {cfg['hidden']} steps {steps} threads {threads}: median {ts[len(ts) // 2]:.2f} ms per step (min {ts[0]:.2f})")


def cmd_seq_bench(model_dir, threads, steps, reps=3):
    model, cfg, feat = build(model_dir)
    s = session(model, threads)
    x = np.random.default_rng(0).standard_normal((steps, 6, cfg["height"], cfg["width"])).astype(np.float32)
    ts = timings(s, {"pairs": x}, reps, 1, steps)
    print(f"ort sequence of {steps} pairs {cfg['width']}x{cfg['height']} threads {threads}: median {ts[len(ts) // 2]:.2f} ms per pair (min {ts[0]:.2f})")


if __name__ == "__main__":
    if sys.argv[1] == "run":
        cmd_run(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5], sys.argv[6], *(int(a) for a in sys.argv[7:]))
    elif sys.argv[1] == "seq-bench":
        cmd_seq_bench(sys.argv[2], *(int(a) for a in sys.argv[3:]))
    elif sys.argv[1] == "lstm-bench":
        cmd_lstm_bench(sys.argv[2], *(int(a) for a in sys.argv[3:]))
    elif sys.argv[1] == "bench":
        cmd_bench(sys.argv[2], int(sys.argv[3]), *(int(a) for a in sys.argv[4:]))
    else:
        sys.exit(__doc__)
