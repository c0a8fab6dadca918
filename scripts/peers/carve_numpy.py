#!/usr/bin/env python3
"""The dense look-up-table carve in numpy, on a scene written by `handclay sim`: what a user
would write instead of handclay's octree (`handclay bench carve` carries the same carve, in
Rust, as its baseline). Every voxel centre of a side³ cube at 2^level cells per side is
projected once into every view (the table, not timed); a carve is one gather per voxel and
view. Warm: the median of --repeat runs after one warm-up. Prints one JSON line.

  python3 scripts/peers/carve_numpy.py --scene DIR --side 256 --centre X Y Z --level 8
"""
import argparse
import json
import pathlib
import statistics
import sys
import time
import zlib

import numpy as np


def read_png_gray(path):
    """8-bit grey or RGB(A) PNG without filters beyond the five standard ones (what handclay
    writes), without a PNG library."""
    data = pathlib.Path(path).read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"{path}: not a PNG")
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h = int.from_bytes(body[0:4], "big"), int.from_bytes(body[4:8], "big")
            depth, ctype = body[8], body[9]
            if depth != 8 or ctype not in (0, 2, 4, 6):
                sys.exit(f"{path}: only 8-bit grey/RGB PNGs (depth {depth}, colour type {ctype})")
            bpp = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            cur = np.zeros(stride, dtype=np.int32)
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + p) & 255
        out[y] = cur
        prev = cur
    return out.reshape(h, w, bpp)[:, :, 0] >= 128


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", required=True, help="folder written by `handclay sim`")
    ap.add_argument("--side", type=float, default=256.0)
    ap.add_argument("--centre", type=float, nargs=3, default=[0.0, 0.0, 0.0])
    ap.add_argument("--level", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    scene = pathlib.Path(a.scene)
    truth = json.loads((scene / "truth.json").read_text())
    n = 1 << a.level
    cell = a.side / n
    lo = np.array(a.centre) - a.side / 2
    axis = (np.arange(n) + 0.5) * cell
    z, y, x = np.meshgrid(axis + lo[2], axis + lo[1], axis + lo[0], indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel(), np.ones(n ** 3)])  # x fastest
    tables, masks = [], []
    t = time.perf_counter()
    for name in truth["cameras"]:
        cam = truth["projections"][name]
        p = np.array(cam["p"])
        # Depth in front of the camera whatever P's scale and sign (as handclay's depth_p).
        s = (1.0 if np.linalg.det(p[:, :3]) >= 0 else -1.0) / np.linalg.norm(p[2, :3])
        h = (p * s) @ pts
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = h[0] / h[2], h[1] / h[2]
        ok = (h[2] > 1e-9) & (u >= 0) & (v >= 0) & (u < cam["width"]) & (v < cam["height"])
        idx = np.where(ok, v.astype(np.int64) * cam["width"] + u.astype(np.int64), 0)
        mask = read_png_gray(scene / f"{name}.png").ravel()
        # Outside the image: a pixel that is never inside (an extra background pixel).
        mask = np.append(mask, False)
        idx[~ok] = mask.size - 1
        tables.append(idx.astype(np.int32))
        masks.append(mask)
    table_s = time.perf_counter() - t

    def carve():
        inside = np.ones(n ** 3, dtype=bool)
        for idx, m in zip(tables, masks):
            inside &= m[idx]
        return inside

    carve()
    times = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        inside = carve()
        times.append((time.perf_counter() - t) * 1e3)
    print(json.dumps({
        "peer": f"numpy {np.__version__} dense look-up-table carve",
        "voxels": n ** 3, "cell_mm": cell, "inside": int(inside.sum()),
        "carve_ms": statistics.median(times), "table_build_s": table_s, "repeat": a.repeat,
    }))


if __name__ == "__main__":
    main()
