#!/usr/bin/env python3
"""Time ONNX Runtime on the network and image of quant's `inference` bench.

The Rust side writes them:

    cargo run --release -p quant --example bench_onnx -- /tmp/bench

which gives `/tmp/bench/bench.onnx` (the float network, input `[1, 3, 72, 88]` = pixel / 256,
output the logit map) and `/tmp/bench/bench_image.npy` (the `[3, 72, 88]` u8 image). This
script then times, on one thread (`intra_op_num_threads = 1`, sequential execution, all graph
optimizations):

- `ort_float32`: the float graph as exported;
- `ort_int8`: the graph quantized statically by `onnxruntime.quantization.quantize_static`,
  QOperator format (QLinearConv), per-tensor scales, int8 activations and weights, MinMax
  calibration on the same image.

Each figure is the median of `--rounds` rounds of `--iters` runs after `--warmup` runs, in
microseconds per image of wall time, so it compares with criterion's median time per
iteration; the process's CPU time per image is printed beside it (on a busy machine the wall
time also counts the time other processes held the core). Install
ONNX Runtime in a virtual environment, e.g.:

    python3 -m venv /tmp/ortvenv && /tmp/ortvenv/bin/pip install onnxruntime numpy onnx
    /tmp/ortvenv/bin/python tools/ort_bench.py /tmp/bench
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnxruntime import quantization as q


def session(path: Path) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


class OneImage(q.CalibrationDataReader):
    """The calibration set of the int8 graph: the bench image."""

    def __init__(self, name: str, x: np.ndarray):
        self.items = iter([{name: x}])

    def get_next(self):
        return next(self.items, None)


def median_us(sess: ort.InferenceSession, feed: dict, warmup: int, iters: int, rounds: int):
    for _ in range(warmup):
        sess.run(None, feed)
    per_round, cpu = [], []
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(iters):
            sess.run(None, feed)
        per_round.append((time.perf_counter() - t0) / iters * 1e6)
        cpu.append((time.process_time() - c0) / iters * 1e6)
    return statistics.median(per_round), min(per_round), max(per_round), statistics.median(cpu)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, help="folder written by the bench_onnx example")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--iters", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()

    image = np.load(a.dir / "bench_image.npy")
    if image.shape != (3, 72, 88) or image.dtype != np.uint8:
        print(f"bench_image.npy is {image.shape} {image.dtype}, expected (3, 72, 88) uint8",
              file=sys.stderr)
        return 1
    x = (image.astype(np.float32) / 256.0)[None]
    float_path = a.dir / "bench.onnx"
    int8_path = a.dir / "bench_int8_qoperator.onnx"

    fsess = session(float_path)
    name = fsess.get_inputs()[0].name
    q.quantize_static(
        str(float_path),
        str(int8_path),
        OneImage(name, x),
        quant_format=q.QuantFormat.QOperator,
        per_channel=False,
        activation_type=q.QuantType.QInt8,
        weight_type=q.QuantType.QInt8,
        calibrate_method=q.CalibrationMethod.MinMax,
    )
    isess = session(int8_path)
    ops = sorted({n.op_type for n in onnx.load(str(int8_path)).graph.node})

    feed = {name: x}
    results = {}
    for key, sess in [("ort_float32", fsess), ("ort_int8", isess)]:
        med, lo, hi, cpu = median_us(sess, feed, a.warmup, a.iters, a.rounds)
        results[key] = {"median_us": med, "min_us": lo, "max_us": hi, "cpu_us": cpu}
    results["onnxruntime"] = ort.__version__
    results["int8_ops"] = ops
    if a.json:
        print(json.dumps(results, indent=1))
    else:
        print(f"onnxruntime {ort.__version__}, one thread; int8 graph ops: {', '.join(ops)}")
        for key in ["ort_float32", "ort_int8"]:
            r = results[key]
            print(f"{key:12} median {r['median_us']:8.1f} us/image "
                  f"(rounds {r['min_us']:.1f} .. {r['max_us']:.1f}; "
                  f"process CPU time {r['cpu_us']:.1f} us/image)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
