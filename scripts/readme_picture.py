#!/usr/bin/env python3
"""Draws the skin (and eyes and teeth) of one or more myoface .glb files side by side into a PNG:
an orthographic front view, flat Lambert shading, painter's algorithm. Only numpy and
matplotlib are needed. Usage: readme_picture.py OUT.png A.glb [B.glb ...]"""
import json
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

DRAWN = ("face", "eye_left_sclera", "eye_right_sclera", "eye_left_iris", "eye_right_iris",
         "eye_left_pupil", "eye_right_pupil", "teeth_upper", "teeth_lower", "mouth_cavity")


def read_glb(path):
    data = open(path, "rb").read()
    magic, _, _ = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF", f"{path} is not a .glb file"
    jlen, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + jlen])
    blen, _ = struct.unpack_from("<II", data, 20 + jlen)
    binary = data[28 + jlen:28 + jlen + blen]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        dtype = {5126: np.float32, 5125: np.uint32}[a["componentType"]]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a["type"]]
        arr = np.frombuffer(binary, dtype, a["count"] * width, v.get("byteOffset", 0))
        return arr.reshape(-1, width) if width > 1 else arr

    parts = []
    for mesh in doc["meshes"]:
        if mesh["name"] not in DRAWN:
            continue
        prim = mesh["primitives"][0]
        color = doc["materials"][prim["material"]]["pbrMetallicRoughness"]["baseColorFactor"]
        parts.append((accessor(prim["attributes"]["POSITION"]),
                      accessor(prim["indices"]).reshape(-1, 3), np.array(color[:3])))
    return parts


def draw(ax, parts):
    light = np.array([0.3, 0.4, 1.0])
    light /= np.linalg.norm(light)
    polys, colors, depth = [], [], []
    for pos, tri, color in parts:
        p = pos[tri]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
        facing = n[:, 2] > -0.2
        shade = 0.25 + 0.75 * np.clip(np.abs(n @ light), 0, 1)
        polys.extend(p[facing][:, :, :2])
        colors.extend(np.clip(color * shade[facing, None], 0, 1))
        depth.extend(p[facing][:, :, 2].mean(axis=1))
    order = np.argsort(depth)
    ax.add_collection(PolyCollection([polys[i] for i in order],
                                     facecolors=[colors[i] for i in order], edgecolors="none"))
    ax.set_xlim(-0.085, 0.085)
    ax.set_ylim(-0.105, 0.09)
    ax.set_aspect("equal")
    ax.axis("off")


def main():
    out, files = sys.argv[1], sys.argv[2:]
    fig, axes = plt.subplots(1, len(files), figsize=(3.2 * len(files), 3.8), dpi=110)
    for ax, f in zip(np.atleast_1d(axes), files):
        draw(ax, read_glb(f))
    fig.patch.set_facecolor("#30343a")
    plt.subplots_adjust(0, 0, 1, 1, 0.02, 0)
    fig.savefig(out, facecolor=fig.get_facecolor())


if __name__ == "__main__":
    main()
