#!/usr/bin/env python3
"""Bakes every scene in scenes/, renders it baked and in reference mode (the pattern evaluated
at each ray hit), compares the pairs, and writes docs/scenes.png (a contact sheet: baked,
reference, difference per scene) and docs/scenes.md (PSNR and SSIM per scene, shaded and
albedo AOV).

Usage: tools/render-scenes.py [--update-docs] [--spp N] [--size N] [SCENE.toml ...]
(default: every scene; scenes whose model is missing, e.g. without ../shared/models, are
skipped with a message). Renders go to target/scenes; docs/scenes.md and docs/scenes.png are
rewritten only with --update-docs, and only from a run of every scene at the scenes' own
settings. SDF_BAKE, SDF_VIEW and CONTACT_SHEET may name prebuilt binaries.
"""
import argparse
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

root = Path(__file__).resolve().parent.parent
parser = argparse.ArgumentParser(description="Bake and render every scene, baked and reference.")
parser.add_argument("scenes", nargs="*", type=Path, help="scene files (default: scenes/*.toml)")
parser.add_argument("--update-docs", action="store_true", help="rewrite docs/scenes.{md,png}")
parser.add_argument("--spp", type=int, help="samples per pixel instead of each scene's")
parser.add_argument("--size", type=int, help="texture size instead of each scene's")
opts = parser.parse_args()
out = root / "target" / "scenes"
out.mkdir(parents=True, exist_ok=True)
if not os.environ.get("SDF_BAKE"):
    subprocess.run(
        ["cargo", "build", "--release", "-q", "-p", "sdf-bake", "-p", "sdf-view", "--bins"],
        cwd=root,
        check=True,
    )
bake = Path(os.environ.get("SDF_BAKE", root / "target/release/sdf-bake"))
view = Path(os.environ.get("SDF_VIEW", root / "target/release/sdf-view"))
sheet = Path(os.environ.get("CONTACT_SHEET", root / "target/release/contact-sheet"))

scenes = [a.resolve() for a in opts.scenes] or sorted((root / "scenes").glob("*.toml"))
full_run = not opts.scenes and opts.spp is None and opts.size is None


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(map(str, cmd))}\n{r.stderr}")
    return r.stdout + r.stderr


def metrics(a, b, diff=None):
    cmd = [view, "compare", a, b] + (["--diff", diff] if diff else [])
    text = run(cmd)
    psnr = re.search(r"PSNR\s+(\S+)", text).group(1)
    ssim = re.search(r"SSIM\s+(\S+)", text).group(1)
    return psnr, ssim


rows, images = [], []
for scene in scenes:
    spec = tomllib.loads(scene.read_text())
    name = scene.stem
    model = spec["model"]
    if not model.startswith("builtin:"):
        model = str((scene.parent / model).resolve())
        if not Path(model).exists():
            print(f"{name}: skipped, {model} is missing")
            continue
    glb = out / f"{name}.glb"
    t0 = time.time()
    run([bake, model, "--preset", spec["preset"], "--seed", spec.get("seed", 1),
         "--size", opts.size or spec.get("size", 2048), "-o", glb, "-q"])
    t_bake = time.time() - t0
    state = glb.with_suffix(".sdfstate")
    common = ["render", "--scene", scene, glb] + (["--spp", opts.spp] if opts.spp else [])
    shots = {}
    for kind, extra in [("baked", []), ("reference", ["--reference", state])]:
        shots[kind] = out / f"{name}_{kind}.png"
        run([view, *common, *extra, "-o", shots[kind]])
        shots[kind + "_albedo"] = out / f"{name}_{kind}_albedo.png"
        run([view, *common, *extra, "--aov", "albedo", "-o", shots[kind + "_albedo"]])
    diff = out / f"{name}_diff.png"
    psnr, ssim = metrics(shots["baked"], shots["reference"], diff)
    apsnr, assim = metrics(shots["baked_albedo"], shots["reference_albedo"])
    rows.append((name, spec["preset"], spec.get("size", 2048), psnr, ssim, apsnr, assim, t_bake))
    images += [shots["baked"], shots["reference"], diff]
    print(f"{name}: shaded PSNR {psnr} dB SSIM {ssim}; albedo PSNR {apsnr} dB SSIM {assim}")

if not rows:
    sys.exit("no scene could be rendered")
if not opts.update_docs:
    run([sheet, out / "scenes.png", 3, *images])
    print(f"renders in {out}; docs unchanged (pass --update-docs to rewrite them)")
    sys.exit(0)
if not full_run or len(rows) != len(scenes):
    sys.exit("--update-docs needs a run of every scene at its own settings; docs unchanged")
run([sheet, root / "docs/scenes.png", 3, *images])
lines = [
    "# Scenes: baked against reference",
    "",
    "Each scene of `scenes/` is baked by `sdf-bake` and rendered by `sdf-view` twice with the same",
    "seed: once with the baked maps (base colour, normal, metallic-roughness), once in reference",
    "mode (colour, roughness, metallic and the relief's normal from the field at every ray hit,",
    "from the texture-state file). Columns of `scenes.png`: baked, reference, difference",
    "(viridis). Regenerate with `tools/render-scenes.py --update-docs` (the shared models come from",
    "`../shared/models`; scenes whose model is absent are skipped).",
    "",
    "Targets: albedo AOV PSNR ≥ 45 dB, shaded PSNR ≥ 40 dB. The albedo AOV averages the scene's",
    "`spp` jittered samples per pixel, at the same positions in both modes. Bake times are",
    "wall-clock on a shared 2-core machine.",
    "",
    "| scene | preset | texture | shaded PSNR (dB) | shaded SSIM | albedo PSNR (dB) | albedo SSIM | bake (s) |",
    "|---|---|---|---|---|---|---|---|",
]
for name, preset, size, psnr, ssim, apsnr, assim, t in rows:
    lines.append(f"| {name} | {preset} | {size}² | {psnr} | {ssim} | {apsnr} | {assim} | {t:.1f} |")
lines += ["", "![baked, reference, difference](scenes.png)", ""]
# Sections of their own (`## ...`, e.g. the Blender cross-check) are other tools' and kept.
doc = root / "docs/scenes.md"
old = doc.read_text() if doc.exists() else ""
kept = old[old.index("\n## ") + 1 :] if "\n## " in old else ""
doc.write_text("\n".join(lines) + ("\n" + kept if kept else ""))
print("wrote docs/scenes.md and docs/scenes.png")
