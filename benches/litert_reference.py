#!/usr/bin/env python3
"""LiteRT (TensorFlow Lite, XNNPACK) latency of .tflite models, as the reference for
benches/tflite.rs: prints one JSON object {model: {"1": ms, "all": ms}} for the models given, each the median
of 60 timed invocations.

usage: litert_reference.py THREADS_ALL MODEL.tflite...
"""
import json
import sys
import time

import numpy as np
from ai_edge_litert.interpreter import Interpreter


def latency(path, threads, runs=60):
    """The median of `runs` timed invocations, ms: the same statistic as the Rust side, and one
    that a burst of load on a shared machine does not move."""
    it = Interpreter(model_path=path, num_threads=threads)
    it.allocate_tensors()
    for d in it.get_input_details():
        it.set_tensor(d["index"], np.random.default_rng(0).random(d["shape"], dtype=np.float32))
    it.invoke()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        it.invoke()
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def main():
    all_threads = int(sys.argv[1])
    out = {}
    for path in sys.argv[2:]:
        out[path] = {"1": latency(path, 1), "all": latency(path, all_threads)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
