#!/usr/bin/env python3
"""LiteRT (TensorFlow Lite, XNNPACK) latency of .tflite models, the reference for
benches/tflite.rs, served so that the bench can take its own timings and LiteRT's in turns.

usage: litert_reference.py THREADS_ALL MODEL.tflite...

Loads every model twice (one thread, THREADS_ALL threads), prints "ready", then answers each
line "MODEL_INDEX THREADS RUNS" on stdin (THREADS is 1 or "all") with one line: a JSON list of
RUNS invocation times in ms. The input tensors are random, as on the Rust side. Ends at EOF.
"""
import json
import sys
import time

import numpy as np
from ai_edge_litert.interpreter import Interpreter


def load(path, threads):
    it = Interpreter(model_path=path, num_threads=threads)
    it.allocate_tensors()
    for d in it.get_input_details():
        it.set_tensor(d["index"], np.random.default_rng(0).random(d["shape"], dtype=np.float32))
    it.invoke()
    return it


def main():
    all_threads = int(sys.argv[1])
    models = [{"1": load(p, 1), "all": load(p, all_threads)} for p in sys.argv[2:]]
    print("ready", flush=True)
    for line in sys.stdin:
        index, threads, runs = line.split()
        it = models[int(index)][threads]
        times = []
        for _ in range(int(runs)):
            t = time.perf_counter()
            it.invoke()
            times.append((time.perf_counter() - t) * 1e3)
        print(json.dumps(times), flush=True)


if __name__ == "__main__":
    main()
