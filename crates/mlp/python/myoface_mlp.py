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

load() checks a file as the Rust loader does (myoface_mlp::Network::load) and raises
WeightFileError, naming the file and the problem, for one that Rust would refuse: a header that
is not a JSON object of UTF-8 text, tensors other than the ten of 17-100-100-100-100-56 or not
float32, byte ranges that overlap, leave gaps or run past the file, values that are not finite,
metadata that is missing or not the network's. infer() takes (n, 17) or (17,) finite AUs and
raises ValueError for another shape, or for outputs too large for float32. save() checks what it
is about to write the same way and writes it whole or not at all (a temporary file beside it,
renamed into place, with the permissions of a file it replaces).
"""

import contextlib
import json
import os
import secrets
import stat
import struct
import sys

import numpy as np

LAYERS = 5
# The widths of the network, input to output (myoface_mlp::LAYER_SIZES).
LAYER_SIZES = [17, 100, 100, 100, 100, 56]
# The input order (myoface_mlp::AU_NAMES).
AU_NAMES = [
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15",
    "AU17", "AU20", "AU23", "AU25", "AU26", "AU45",
]
FORMAT = "myoface-mlp"
FORMAT_VERSION = "1"
# safetensors' own bound on a header.
MAX_HEADER_BYTES = 100_000_000
# AuNormalization::MIN_STD: an AU whose deviation is this or less never varied in training.
MIN_STD = 1e-3
# f32::MAX: the bound of an input without a training range.
F32_MAX = float(np.finfo(np.float32).max)


class WeightFileError(ValueError):
    """A file that is not a myoface network: the message names the file and the problem."""


def _shape_of(name):
    k, kind = int(name.split(".")[1]), name.split(".")[2]
    return [LAYER_SIZES[k + 1], LAYER_SIZES[k]] if kind == "weight" else [LAYER_SIZES[k + 1]]


TENSOR_NAMES = [f"layers.{k}.{kind}" for k in range(LAYERS) for kind in ("weight", "bias")]


def _no_constant(name):
    # JSON has no NaN or Infinity (Python's json reads them; serde_json, as Rust does, does not).
    raise ValueError(f"{name} is not JSON")


# What Rust's str::trim takes away (Unicode's White_Space); Python's str.strip also takes the
# information separators U+001C to U+001F, which Rust keeps.
_RUST_WHITESPACE = "\t\n\v\f\r \x85\xa0\u1680" + "".join(map(chr, range(0x2000, 0x200B))) + "\u2028\u2029\u202f\u205f\u3000"


def _a_name(n):
    """Whether `n` is an output name Rust takes: text that is not all white space, and UTF-8
    (JSON's lone surrogate escapes, which serde_json refuses, are not)."""
    if not isinstance(n, str) or not n.strip(_RUST_WHITESPACE):
        return False
    try:
        n.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _parse(data, origin):
    """The network in the bytes of a weight file; `origin` names them in errors."""

    def bad(why):
        return WeightFileError(f"{origin}: {why}")

    if len(data) < 8:
        raise bad(f"{len(data)} bytes, too short for a safetensors file")
    (header_len,) = struct.unpack("<Q", data[:8])
    if header_len > MAX_HEADER_BYTES:
        raise bad(f"its header claims {header_len} bytes, more than safetensors' {MAX_HEADER_BYTES}")
    if header_len > len(data) - 8:
        raise bad(f"its header claims {header_len} bytes; the file has {len(data) - 8} after the length")
    try:
        header = json.loads(data[8 : 8 + header_len].decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError as e:
        raise bad(f"the header is not UTF-8 text ({e})") from None
    except (ValueError, RecursionError) as e:
        # RecursionError: nesting deeper than Python's stack (serde_json stops at 128 levels).
        raise bad(f"the header is not JSON ({type(e).__name__}: {e})") from None
    if not isinstance(header, dict):
        raise bad("the header is not a JSON object")
    meta = header.pop("__metadata__", {})
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise bad("__metadata__ is not an object of strings")
    body = data[8 + header_len :]
    spans = []
    for name, info in header.items():
        if name not in TENSOR_NAMES:
            raise bad(f"unexpected tensor `{name}`; a network has {', '.join(TENSOR_NAMES)}")
        if not isinstance(info, dict):
            raise bad(f"tensor `{name}` is not described by an object")
        if info.get("dtype") != "F32":
            raise bad(f"tensor `{name}` is {info.get('dtype')}, expected F32 (numpy: astype(np.float32))")
        shape, offsets = info.get("shape"), info.get("data_offsets")
        # Whole numbers, not 100.0 (which equals 100 in Python; Rust reads sizes as integers).
        if not (isinstance(shape, list) and all(type(d) is int for d in shape)) or shape != _shape_of(name):
            raise bad(f"tensor `{name}` has shape {shape}, expected {_shape_of(name)}")
        ints = isinstance(offsets, list) and len(offsets) == 2 and all(type(v) is int for v in offsets)
        if not ints or not 0 <= offsets[0] <= offsets[1]:
            raise bad(f"tensor `{name}` has byte range {offsets}, not two offsets in order")
        if offsets[1] - offsets[0] != 4 * int(np.prod(shape)):
            raise bad(f"tensor `{name}` has {offsets[1] - offsets[0]} bytes for shape {shape}")
        spans.append((offsets[0], offsets[1], name))
    for name in TENSOR_NAMES:
        if name not in header:
            raise bad(f"missing tensor `{name}`")
    # As safetensors: the tensors' bytes follow one another, from the first byte to the last.
    end = 0
    for start, stop, name in sorted(spans):
        if start != end:
            raise bad(f"tensor `{name}` starts at byte {start} of the data, expected {end}: byte ranges overlap or leave a gap")
        end = stop
    if end != len(body):
        raise bad(f"the tensors end at byte {end} of the data, which has {len(body)}")
    tensors = {}
    for start, stop, name in spans:
        arr = np.frombuffer(body[start:stop], dtype="<f4").reshape(_shape_of(name)).astype(np.float32)
        if not np.isfinite(arr).all():
            raise bad(f"tensor `{name}` holds a value that is not finite at index {int(np.argmin(np.isfinite(arr.ravel())))}")
        tensors[name] = arr

    def field(key, required=True):
        if key not in meta:
            if required:
                raise bad(f"metadata `{key}` is missing")
            return None
        try:
            return json.loads(meta[key], parse_constant=_no_constant)
        except (ValueError, RecursionError) as e:
            raise bad(f"metadata `{key}` is not JSON ({type(e).__name__}: {e})") from None

    def numbers17(key, required=True):
        if key not in meta and not required:
            return None
        v = field(key)
        if not (isinstance(v, list) and len(v) == 17 and all(type(x) in (int, float) for x in v)):
            raise bad(f"metadata `{key}` is not a list of 17 numbers")
        try:
            return np.array([float(x) for x in v], dtype=np.float32)
        except OverflowError:
            # An integer too large for a float (1 and 400 zeros): not finite in float32 either.
            raise bad(f"metadata `{key}` holds a value that is not finite in float32") from None

    if meta.get("format") != FORMAT:
        raise bad(f"metadata `format` is {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise bad(f"metadata `format_version` is {meta.get('format_version')!r}; this reads version {FORMAT_VERSION}")
    if field("inputs") != AU_NAMES:
        raise bad(f"metadata `inputs` is not the network's input order {AU_NAMES}")
    outputs = field("outputs")
    if not (isinstance(outputs, list) and len(outputs) == LAYER_SIZES[-1] and all(_a_name(n) for n in outputs)):
        raise bad(f"metadata `outputs` is not a list of {LAYER_SIZES[-1]} names")
    if len(set(outputs)) != len(outputs):
        raise bad("metadata `outputs` names an output twice")
    mean, std = numbers17("au_mean"), numbers17("au_std")
    # Files written before the training range was kept have none: no bound.
    au_min = numbers17("au_min", required=False)
    au_max = numbers17("au_max", required=False)
    au_min = np.full(17, -F32_MAX, dtype=np.float32) if au_min is None else au_min
    au_max = np.full(17, F32_MAX, dtype=np.float32) if au_max is None else au_max
    for name, v in [("au_mean", mean), ("au_std", std), ("au_min", au_min), ("au_max", au_max)]:
        if not np.isfinite(v).all():
            raise bad(f"metadata `{name}` holds a value that is not finite in float32")
    if not (std > 0).all():
        raise bad("metadata `au_std` holds a deviation that is not above 0")
    if not (au_min <= au_max).all():
        raise bad("metadata `au_min` is above `au_max` for an AU")
    return {
        "weights": [tensors[f"layers.{k}.weight"] for k in range(LAYERS)],
        "biases": [tensors[f"layers.{k}.bias"] for k in range(LAYERS)],
        "inputs": AU_NAMES,
        "outputs": outputs,
        "au_mean": mean,
        "au_std": std,
        "au_min": au_min,
        "au_max": au_max,
        "metadata": meta,
    }


def load(path):
    """The network in a weight file: a dict of numpy arrays and the metadata."""
    with open(path, "rb") as f:
        data = f.read()
    return _parse(data, path)


def infer(net, aus):
    """Outputs (n, 56) for AU intensities (n, 17), or (56,) for (17,), computed in float64."""
    a = np.asarray(aus)
    if a.dtype.kind not in "fiu" or a.ndim not in (1, 2) or a.shape[-1] != len(AU_NAMES):
        raise ValueError(f"expected AU intensities of shape (n, 17) or (17,) as numbers, got {a.dtype} of shape {a.shape}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise ValueError(f"AU value {a.ravel()[np.argmin(np.isfinite(a.ravel()))]} at index {int(np.argmin(np.isfinite(a.ravel())))} is not finite")
    std = net["au_std"].astype(np.float64)
    varied = std > np.float32(MIN_STD)
    # Held to the training range first, as AuNormalization::apply does.
    held = np.clip(a, net["au_min"], net["au_max"])
    x = np.where(varied, (held - net["au_mean"]) / std, 0.0)
    for k in range(LAYERS):
        x = x @ net["weights"][k].astype(np.float64).T + net["biases"][k]
        if k + 1 < LAYERS:
            x = np.maximum(x, 0.0)
    with np.errstate(over="ignore"):
        if not np.isfinite(x.astype(np.float32)).all():
            raise ValueError("the network's outputs are too large for float32 for these inputs")
    return x


def _to_bytes(net):
    arrays = []
    for k in range(LAYERS):
        arrays.append((f"layers.{k}.weight", np.ascontiguousarray(net["weights"][k], dtype="<f4")))
        arrays.append((f"layers.{k}.bias", np.ascontiguousarray(net["biases"][k], dtype="<f4")))
    header = {}
    offset = 0
    for name, arr in arrays:
        header[name] = {"dtype": "F32", "shape": list(arr.shape), "data_offsets": [offset, offset + arr.nbytes]}
        offset += arr.nbytes
    numbers = lambda v: json.dumps([float(x) for x in np.asarray(v, dtype=np.float32)])
    meta = dict(net.get("metadata", {}))
    meta.update(
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "inputs": json.dumps(list(net["inputs"])),
            "outputs": json.dumps(list(net["outputs"])),
            "au_mean": numbers(net["au_mean"]),
            "au_std": numbers(net["au_std"]),
            "au_min": numbers(net["au_min"]),
            "au_max": numbers(net["au_max"]),
        }
    )
    header["__metadata__"] = meta
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)  # keep the tensor data 8-byte aligned
    return struct.pack("<Q", len(text)) + text + b"".join(arr.tobytes() for _, arr in arrays)


def save(net, path):
    """Writes a network dict (as load() returns) as a safetensors file of float32 arrays, after
    checking it as load() would, whole or not at all: to a temporary file beside `path`, renamed
    into place. As the Rust writer does, a regular file replaced lends its permissions, and a link
    at `path` is replaced by the file (its target left as it was)."""
    data = _to_bytes(net)
    _parse(data, f"the network to be written to {path}")
    folder = os.path.dirname(os.path.abspath(path))
    staging = os.path.join(folder, f".{os.path.basename(path)}.{secrets.token_hex(6)}.partial")
    # Created with 0o666 less the umask, as a new file is.
    fd = os.open(staging, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        with contextlib.suppress(FileNotFoundError):
            old = os.lstat(path)
            if stat.S_ISREG(old.st_mode):
                os.chmod(staging, stat.S_IMODE(old.st_mode))
        os.replace(staging, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(staging)
        raise


def main(argv):
    try:
        if len(argv) == 5 and argv[1] == "infer":
            net = load(argv[2])
            raw = np.fromfile(argv[3], dtype=np.uint8)
            row = 4 * len(AU_NAMES)
            if raw.size % row:
                raise ValueError(f"{argv[3]} holds {raw.size} bytes, not whole rows of 17 float32 ({row} bytes)")
            aus = raw.view("<f4").reshape(-1, len(AU_NAMES))
            infer(net, aus).astype("<f4").tofile(argv[4])
            return 0
        if len(argv) == 4 and argv[1] == "copy":
            save(load(argv[2]), argv[3])
            return 0
    except (OSError, ValueError) as e:
        print(f"myoface_mlp.py: error: {e}", file=sys.stderr)
        return 1
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
