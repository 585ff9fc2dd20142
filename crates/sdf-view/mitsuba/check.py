#!/usr/bin/env python3
"""Cross-check sdf-view against Mitsuba 3 (scalar_rgb) on a textured diffuse model.

Both renderers get the same camera (exported by `sdf-view render --print-camera`), a constant
environment of radiance 1, a diffuse BSDF with the sRGB texture, a box pixel filter and the same
spp; the two linear EXRs are then compared with `sdf-view compare` (PSNR on clamped sRGB values).

    pip install mitsuba
    cargo build --release -p sdf-view
    python3 crates/sdf-view/mitsuba/check.py            # spot + spot_texture, 256 spp
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
MODELS = os.path.abspath(os.path.join(ROOT, "..", "shared", "models"))


def display_values(mi, path):
    """Linear EXR -> clamped sRGB values, flat RGB list."""
    bmp = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    lin = list(mi.TensorXf(bmp).array)
    enc = lambda c: 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055
    return [enc(min(max(c, 0.0), 1.0)) for c in lin]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sdf-view", default=os.path.join(ROOT, "target", "release", "sdf-view"))
    ap.add_argument("--model", default=os.path.join(MODELS, "spot.obj"))
    ap.add_argument("--texture", default=os.path.join(MODELS, "spot_texture.png"))
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--max-depth", type=int, default=8, help="bounces (sdf-view convention)")
    ap.add_argument("--azimuth", type=float, default=35.0)
    ap.add_argument("--elevation", type=float, default=20.0)
    ap.add_argument("--out", default=None, help="directory for the images (default: a temp dir)")
    ap.add_argument("--min-psnr", type=float, default=30.0)
    args = ap.parse_args()

    for p in (args.sdf_view, args.model, args.texture):
        if not os.path.exists(p):
            sys.exit(f"check.py: {p} not found")
    out = args.out or tempfile.mkdtemp(prefix="sdf-view-mitsuba-")
    os.makedirs(out, exist_ok=True)
    ours = os.path.join(out, "sdf-view.exr")
    theirs = os.path.join(out, "mitsuba.exr")

    # 1. Our render; --print-camera gives the exact look-from/look-at/up/fov it used.
    cmd = [args.sdf_view, "render", args.model, "--texture", args.texture, "-o", ours,
           "--spp", str(args.spp), "--width", str(args.width), "--height", str(args.height),
           "--max-depth", str(args.max_depth), "--sky", "1", "--lambert", "--print-camera",
           "--azimuth", str(args.azimuth), "--elevation", str(args.elevation), "--quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"sdf-view failed: {res.stderr.strip()}")
    cam = dict(re.findall(r"--([a-z-]+) (\S+)", res.stdout))
    vec = lambda s: [float(c) for c in s.split(",")]
    origin, target, up = vec(cam["look-from"]), vec(cam["look-at"]), vec(cam["up"])
    fov = float(cam["fov"])
    print(f"camera: from {origin} at {target} up {up} fov {fov} (vertical)")

    # 2. Mitsuba with the same setup.
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    scene = mi.load_dict({
        "type": "scene",
        # Mitsuba's max_depth counts the camera segment too: ours + 1.
        "integrator": {"type": "path", "max_depth": args.max_depth + 1},
        "sensor": {
            "type": "perspective",
            "fov": fov,
            "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(origin=origin, target=target, up=up),
            "film": {"type": "hdrfilm", "width": args.width, "height": args.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": args.spp},
        },
        "env": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
        "model": {
            "type": "obj",
            "filename": args.model,
            # OBJ v points up; Mitsuba flips it on load (flip_tex_coords, default true), as we do.
            "bsdf": {"type": "twosided", "bsdf": {
                "type": "diffuse",
                # raw = False: the PNG is sRGB-decoded to linear, as in sdf-view.
                "reflectance": {"type": "bitmap", "filename": args.texture,
                                "filter_type": "bilinear", "raw": False},
            }},
        },
    })
    img = mi.render(scene, spp=args.spp)
    mi.util.write_bitmap(theirs, img, write_async=False)

    # 3. Compare.
    diff = os.path.join(out, "diff.png")
    res = subprocess.run([args.sdf_view, "compare", ours, theirs, "--diff", diff],
                         capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"compare failed: {res.stderr.strip()}")
    print(res.stdout.strip())
    # The white background inflates the full-image PSNR; also report it over the model only
    # (pixels that are not background in either image), on the same clamped sRGB values.
    a, b = display_values(mi, ours), display_values(mi, theirs)
    se, n = 0.0, 0
    for i in range(0, len(a), 3):
        pa, pb = a[i:i + 3], b[i:i + 3]
        if min(pa) < 0.999 or min(pb) < 0.999:
            se += sum((x - y) ** 2 for x, y in zip(pa, pb))
            n += 3
    if n:
        import math
        print(f"PSNR over the model ({n // 3} px): {10 * math.log10(n / se):.3f} dB")
    print(f"images in {out}")
    psnr = float(re.search(r"PSNR (\S+)", res.stdout).group(1))
    if psnr < args.min_psnr:
        sys.exit(f"PSNR {psnr:.2f} dB below {args.min_psnr} dB")


if __name__ == "__main__":
    main()
