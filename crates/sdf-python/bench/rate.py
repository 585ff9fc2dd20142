#!/usr/bin/env python3
"""Evaluation rate of a texture state, points per second, three ways in one run:

- `Texture.evaluate` (the Python package: numpy in and out, all cores, GIL released);
- the `sdf` Mitsuba texture's `eval` in `llvm_ad_rgb` on one wavefront (Dr.Jit array to numpy,
  the same evaluation, back to a Dr.Jit array);
- the C API `sdf_texture_evaluate_many` through ctypes (one thread: it loops on the caller's
  thread), if `libsdf_plugin.so` is given or found in target/{wheel,release}.

    python3 crates/sdf-python/bench/rate.py STATE.sdfstate [--points 1000000] [--plugin LIB]
"""

import argparse
import ctypes
import glob
import os
import time

import numpy as np

import sdf_textures as sdf

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def best(f, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


class Sample(ctypes.Structure):
    _fields_ = [("colour", ctypes.c_float * 3), ("field", ctypes.c_float), ("region", ctypes.c_uint32),
                ("label", ctypes.c_uint32), ("weight", ctypes.c_float)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("state")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--plugin", default=None)
    args = ap.parse_args()
    tex = sdf.Texture.load(args.state)
    rng = np.random.default_rng(1)
    v = tex.positions
    # Points on (near) the surface, in random order like a wavefront's hits.
    pts = (v[rng.integers(0, len(v), args.points)]
           + rng.normal(0, 1e-3, (args.points, 3))).astype(np.float32)
    n = len(pts)
    rows = []
    t = best(lambda: tex.evaluate(pts))
    rows.append(("Texture.evaluate (numpy, all cores)", n / t))

    import mitsuba as mi
    import drjit as dr
    mi.set_variant("llvm_ad_rgb")
    import sdf_textures.mitsuba
    sdf_textures.mitsuba.register()
    mt = mi.load_dict({"type": "sdf", "filename": args.state})
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(pts.T)
    dr.eval(si.p)

    def mitsuba_eval():
        c = mt.eval(si)
        dr.eval(c)

    t = best(mitsuba_eval)
    rows.append(("Mitsuba sdf texture eval, llvm_ad_rgb (one wavefront)", n / t))

    lib = args.plugin or next(iter(sorted(
        glob.glob(os.path.join(ROOT, "target", "wheel", "libsdf_plugin.so"))
        + glob.glob(os.path.join(ROOT, "target", "release", "libsdf_plugin.so")))), None)
    if lib:
        c = ctypes.CDLL(lib)
        c.sdf_texture_load.restype = ctypes.c_void_p
        c.sdf_texture_load.argtypes = [ctypes.c_char_p]
        c.sdf_texture_evaluate_many.restype = ctypes.c_int64
        c.sdf_texture_evaluate_many.argtypes = [ctypes.c_void_p, ctypes.c_size_t,
                                                ctypes.POINTER(ctypes.c_float),
                                                ctypes.POINTER(Sample), ctypes.POINTER(ctypes.c_uint8)]
        h = c.sdf_texture_load(args.state.encode())
        out = (Sample * n)()
        hits = (ctypes.c_uint8 * n)()
        p = pts.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
        t = best(lambda: c.sdf_texture_evaluate_many(h, n, p, out, hits), repeat=2)
        rows.append(("C API sdf_texture_evaluate_many (one thread)", n / t))
    else:
        print("C API: skipped (no libsdf_plugin.so: cargo build --profile wheel -p sdf-plugin)")
    print(f"{n} points, {os.cpu_count()} cores, state {args.state}")
    for name, rate in rows:
        print(f"| {name} | {rate / 1e3:.1f} k points/s |")


if __name__ == "__main__":
    main()
