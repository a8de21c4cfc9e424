#!/usr/bin/env python3
"""LiteRT (TensorFlow Lite, XNNPACK) latency of .tflite models, as the reference for
benches/tflite.rs: prints one JSON object {model: {"1": ms, "all": ms}} for the models given.

usage: litert_reference.py THREADS_ALL MODEL.tflite...
"""
import json
import sys
import time

import numpy as np
from ai_edge_litert.interpreter import Interpreter


def latency(path, threads, runs=30):
    it = Interpreter(model_path=path, num_threads=threads)
    it.allocate_tensors()
    for d in it.get_input_details():
        it.set_tensor(d["index"], np.random.default_rng(0).random(d["shape"], dtype=np.float32))
    it.invoke()
    t = time.perf_counter()
    for _ in range(runs):
        it.invoke()
    return (time.perf_counter() - t) / runs * 1e3


def main():
    all_threads = int(sys.argv[1])
    out = {}
    for path in sys.argv[2:]:
        out[path] = {"1": latency(path, 1), "all": latency(path, all_threads)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
