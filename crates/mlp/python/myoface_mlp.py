#!/usr/bin/env python3
"""Read, run and write myoface's AU-to-muscle network with numpy alone.

A weight file is safetensors: an 8-byte little-endian header length, a JSON header, then the
raw tensor bytes. The header names each tensor's dtype, shape and byte range, and its
"__metadata__" holds strings: "inputs" and "outputs" (JSON name lists), "au_mean", "au_std",
"au_min" and "au_max" (JSON number lists). The network is relu(W x + b) for layers.0 to
layers.3 and W x + b for layers.4, on x = (aus' - au_mean) / au_std, where aus' is aus held to
au_min..au_max (the training range; none in files written before it was kept), with x = 0 for
an AU whose au_std is at most 1e-3 (one that never varied in training).

As a module:   net = load("weights.safetensors"); y = infer(net, aus)   # aus: (n, 17)
From a shell:  myoface_mlp.py infer WEIGHTS IN.f32 OUT.f32   (raw little-endian float32, n x 17
                                                             in, n x 56 out)
               myoface_mlp.py copy WEIGHTS OUT.safetensors    (read, then write with save())
"""

import json
import struct
import sys

import numpy as np

LAYERS = 5
DTYPES = {"F32": "<f4", "F64": "<f8", "F16": "<f2"}


def load(path):
    """The network in a weight file: a dict of numpy arrays and the metadata."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    (header_len,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + header_len])
    meta = header.pop("__metadata__", {})
    body = data[8 + header_len :]
    tensors = {}
    for name, info in header.items():
        start, end = info["data_offsets"]
        dtype = np.dtype(DTYPES[info["dtype"]])
        # frombuffer on a slice copies nothing; .copy() gives an aligned, writable array.
        arr = np.frombuffer(body[start:end], dtype=dtype).reshape(info["shape"]).copy()
        tensors[name] = arr.astype(np.float32)
    return {
        "weights": [tensors[f"layers.{k}.weight"] for k in range(LAYERS)],
        "biases": [tensors[f"layers.{k}.bias"] for k in range(LAYERS)],
        "inputs": json.loads(meta["inputs"]),
        "outputs": json.loads(meta["outputs"]),
        "au_mean": np.array(json.loads(meta["au_mean"]), dtype=np.float32),
        "au_std": np.array(json.loads(meta["au_std"]), dtype=np.float32),
        # Each input's range in training; a file written before it was kept has none.
        "au_min": np.array(json.loads(meta.get("au_min", "null")) or [-F32_MAX] * 17, dtype=np.float32),
        "au_max": np.array(json.loads(meta.get("au_max", "null")) or [F32_MAX] * 17, dtype=np.float32),
        "metadata": meta,
    }


# AuNormalization::MIN_STD: an AU whose deviation is this or less never varied in training.
MIN_STD = 1e-3
# f32::MAX: the bound of an input without a training range.
F32_MAX = float(np.finfo(np.float32).max)


def infer(net, aus):
    """Outputs (n, 56) for AU intensities (n, 17), computed in float64."""
    std = net["au_std"].astype(np.float64)
    varied = std > np.float32(MIN_STD)
    # Held to the training range first, as AuNormalization::apply does.
    held = np.clip(np.asarray(aus, dtype=np.float64), net["au_min"], net["au_max"])
    x = np.where(varied, (held - net["au_mean"]) / std, 0.0)
    for k in range(LAYERS):
        x = x @ net["weights"][k].astype(np.float64).T + net["biases"][k]
        if k + 1 < LAYERS:
            x = np.maximum(x, 0.0)
    return x


def save(net, path):
    """Writes a network dict (as load() returns) as a safetensors file of float32 arrays."""
    arrays = []
    for k in range(LAYERS):
        arrays.append((f"layers.{k}.weight", net["weights"][k]))
        arrays.append((f"layers.{k}.bias", net["biases"][k]))
    header = {}
    offset = 0
    for name, arr in arrays:
        size = np.asarray(arr, dtype="<f4").nbytes
        header[name] = {"dtype": "F32", "shape": list(np.shape(arr)), "data_offsets": [offset, offset + size]}
        offset += size
    meta = dict(net.get("metadata", {}))
    meta.update(
        {
            "format": "myoface-mlp",
            "format_version": "1",
            "inputs": json.dumps(net["inputs"]),
            "outputs": json.dumps(net["outputs"]),
            "au_mean": json.dumps([float(v) for v in net["au_mean"]]),
            "au_std": json.dumps([float(v) for v in net["au_std"]]),
            "au_min": json.dumps([float(v) for v in net["au_min"]]),
            "au_max": json.dumps([float(v) for v in net["au_max"]]),
        }
    )
    header["__metadata__"] = meta
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)  # keep the tensor data 8-byte aligned
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for _, arr in arrays:
            f.write(np.ascontiguousarray(arr, dtype="<f4").tobytes())


def main(argv):
    if len(argv) == 5 and argv[1] == "infer":
        net = load(argv[2])
        aus = np.fromfile(argv[3], dtype="<f4").reshape(-1, len(net["inputs"]))
        infer(net, aus).astype("<f4").tofile(argv[4])
        return 0
    if len(argv) == 4 and argv[1] == "copy":
        save(load(argv[2]), argv[3])
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
