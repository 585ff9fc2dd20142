#!/usr/bin/env python3
"""Builds the add-on into an installable Blender extension zip, as `blender --command
extension build` would: the package's files at the zip's root, blender_manifest.toml
among them, `[build] paths_exclude_pattern` left out. Checks the manifest's required
fields first; the tests compare the zip with the one Blender's own tool builds and run its
validator on it (it needs the bpy wheel, this script only Python).

Usage: python tools/blender/build.py [-o OUT.zip]
(default: target/blender/<id>-<version>.zip under the repository). Prints the zip's path.
"""
import argparse
import fnmatch
import os
import sys
import tomllib
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PACKAGE = HERE / "sdf_texture_bake"
REQUIRED = ["schema_version", "id", "version", "name", "tagline", "maintainer", "type", "blender_version_min", "license"]


def excluded(rel, patterns):
    parts = rel.split("/")
    for pat in patterns:
        if pat.endswith("/"):
            if any(fnmatch.fnmatch(p, pat[:-1]) for p in parts[:-1]):
                return True
        elif fnmatch.fnmatch(parts[-1], pat) or fnmatch.fnmatch(rel, pat):
            return True
    return False


def default_output(manifest=None):
    """target/blender/<id>-<version>.zip, the name Blender's own build gives."""
    manifest = manifest or tomllib.loads((PACKAGE / "blender_manifest.toml").read_text())
    return HERE.parent.parent / "target" / "blender" / f"{manifest['id']}-{manifest['version']}.zip"


def build(out=None):
    manifest = tomllib.loads((PACKAGE / "blender_manifest.toml").read_text())
    missing = [k for k in REQUIRED if k not in manifest]
    if missing:
        sys.exit(f"build.py: blender_manifest.toml lacks {', '.join(missing)}")
    if manifest["type"] != "add-on" or not (PACKAGE / "__init__.py").is_file():
        sys.exit("build.py: an add-on needs type = \"add-on\" and an __init__.py")
    patterns = manifest.get("build", {}).get("paths_exclude_pattern", [])
    out = Path(out) if out else default_output(manifest)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(PACKAGE.rglob("*")):
            rel = path.relative_to(PACKAGE).as_posix()
            if path.is_file() and not excluded(rel, patterns):
                # Fixed timestamps: the same sources give the same zip.
                info = zipfile.ZipInfo(rel, date_time=(2020, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                z.writestr(info, path.read_bytes())
    os.replace(tmp, out)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", help="zip to write")
    print(build(parser.parse_args().output))
