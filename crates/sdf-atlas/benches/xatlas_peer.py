#!/usr/bin/env python3
"""The peer figures for `cargo bench -p sdf-atlas`: xatlas (`pip install xatlas`, the Python
bindings, default options) on the same OBJ files, one line per model.

    python3 crates/sdf-atlas/benches/xatlas_peer.py ../shared/models/bunny.obj [--subdivide N] ...

`--subdivide N` splits every triangle into four N times at edge midpoints first, like the
bench's subdivided bunny. xatlas's utilisation is its own: chart texels over the texels of
an atlas whose size it chooses (padding 1 texel by default), not the area-based figure
sdf-atlas reports.
"""
import sys
import time

import numpy as np

try:
    import xatlas
except ImportError:
    print("xatlas_peer: skipped: `pip install xatlas` first")
    sys.exit(0)


def load(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(t.split("/")[0]) for t in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(v) + i for i in idx]
                for k in range(1, len(idx) - 1):
                    f.append([idx[0], idx[k], idx[k + 1]])
    return np.array(v, np.float64), np.array(f, np.int64)


def subdivide(v, f):
    """One level of midpoint subdivision (each triangle into four), shared edge midpoints."""
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(edges, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mid = len(v) + inv
    n = len(f)
    m01, m12, m20 = mid[:n], mid[n : 2 * n], mid[2 * n :]
    v = np.concatenate([v, 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])])
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    f = np.concatenate(
        [
            np.stack([a, m01, m20], 1),
            np.stack([m01, b, m12], 1),
            np.stack([m20, m12, c], 1),
            np.stack([m01, m12, m20], 1),
        ]
    )
    return v, f


def main():
    args = sys.argv[1:]
    levels = 0
    paths = []
    while args:
        a = args.pop(0)
        if a == "--subdivide":
            levels = int(args.pop(0))
        else:
            paths.append(a)
    for path in paths:
        v, f = load(path)
        for _ in range(levels):
            v, f = subdivide(v, f)
        t = time.time()
        atlas = xatlas.Atlas()
        atlas.add_mesh(v.astype(np.float32), f.astype(np.uint32))
        atlas.generate()
        dt = time.time() - t
        name = path + (f" subdivided x{levels}" if levels else "")
        print(
            f"{name}: {len(f)} triangles, xatlas {atlas.chart_count} charts, "
            f"{atlas.atlas_count} atlas {atlas.width}x{atlas.height}, "
            f"utilisation {atlas.utilization:.3f}, {dt:.1f} s",
            flush=True,
        )


main()
