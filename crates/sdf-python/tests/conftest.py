"""Shared helpers for the sdf_textures tests: the workspace's binaries, a baked pebble, a
small glTF and PNG reader (so the tests need nothing beyond numpy and, for the Mitsuba
tests, mitsuba)."""

import json
import os
import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

import sdf_textures as sdf

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def binary(name):
    """The workspace's `name` binary: $SDF_BIN_DIR/name, else target/{release,debug}/name."""
    dirs = [os.environ.get("SDF_BIN_DIR", "")] + [
        os.path.join(ROOT, "target", p) for p in ("release", "debug")
    ]
    for d in dirs:
        p = os.path.join(d, name)
        if d and os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


def absent(name):
    """A missing binary skips the test, or fails it where SDF_BIN_DIR names where it must be."""
    why = f"the {name} binary is absent (cargo build -p {name})"
    if os.environ.get("SDF_BIN_DIR"):
        pytest.fail(f"{why}: not in SDF_BIN_DIR={os.environ['SDF_BIN_DIR']}")
    pytest.skip(f"skipped: {why}")


@pytest.fixture(scope="session")
def sdf_bake():
    p = binary("sdf-bake")
    if p is None:
        absent("sdf-bake")
    return p


@pytest.fixture(scope="session")
def sdf_view():
    p = binary("sdf-view")
    if p is None:
        absent("sdf-view")
    return p


def cli_error(cmd):
    """The one-line message a failing command prints, without its `tool: error: ` prefix."""
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode != 0, f"{cmd} should fail"
    line = res.stderr.strip().splitlines()[-1]
    return line.split(": error: ", 1)[1]


@pytest.fixture(scope="session")
def pebble(tmp_path_factory):
    """builtin:pebble baked with giraffe into a .gltf (external PNG), 1024² texels."""
    d = tmp_path_factory.mktemp("pebble")
    out = d / "pebble.gltf"
    report = sdf.bake("builtin:pebble", "giraffe", str(out), size=1024, seed=2, samples=4)
    return {"dir": d, "gltf": out, "state": d / "pebble.sdfstate", "report": report}


def read_png(path):
    """8-bit RGB(A)/grey PNG -> H×W×C uint8 (what the workspace's encoder writes)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, colour, _, _, interlace = ihdr
    assert depth == 8 and interlace == 0, "only 8-bit, non-interlaced PNGs"
    c = {0: 1, 2: 3, 4: 2, 6: 4}[colour]
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + w * c)
    out = np.zeros((h, w * c), dtype=np.int32)
    prev = np.zeros(w * c, dtype=np.int32)
    for y in range(h):
        f, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        row = np.zeros(w * c, dtype=np.int32)
        for x in range(w * c):
            a = row[x - c] if x >= c else 0
            b = prev[x]
            cc = prev[x - c] if x >= c else 0
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - cc), abs(a - cc), abs(a + b - 2 * cc)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else cc)
            row[x] = (line[x] + p) & 255
        out[y], prev = row, row
    return out.reshape(h, w, c).astype(np.uint8)


def srgb8(linear):
    """Linear [0, 1] -> sRGB 8-bit, as sdf_core::encode_srgb8 (to within its 4096-step table)."""
    x = np.clip(linear, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.floor(s * 255 + 0.5).astype(np.int32)


_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_TYPES = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def read_gltf(path):
    """A .gltf (external buffers) -> (world positions V×3, base-colour UVs V×2, faces F×3,
    base-colour image path): every triangle primitive of the default scene, node transforms
    applied (matrix or TRS)."""
    path = os.fspath(path)
    doc = json.load(open(path))
    here = os.path.dirname(path)
    buffers = [open(os.path.join(here, b["uri"]), "rb").read() for b in doc["buffers"]]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        k = _COMPONENTS[a["type"]]
        dt = np.dtype(_TYPES[a["componentType"]])
        stride = v.get("byteStride", k * dt.itemsize)
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        raw = np.frombuffer(buffers[v["buffer"]], dtype=np.uint8,
                            count=stride * (a["count"] - 1) + k * dt.itemsize, offset=start)
        rows = [raw[j * stride:j * stride + k * dt.itemsize].view(dt) for j in range(a["count"])] \
            if stride != k * dt.itemsize else [raw.view(dt)]
        return np.concatenate(rows).reshape(a["count"], k)

    def local(node):
        if "matrix" in node:
            return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        t = np.eye(4)
        x, y, z, w = node.get("rotation", [0, 0, 0, 1])
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        t[:3, :3] = r * np.array(node.get("scale", [1, 1, 1]))
        t[:3, 3] = node.get("translation", [0, 0, 0])
        return t

    pos, uv, faces, image = [], [], [], None

    def visit(n, parent):
        node = doc["nodes"][n]
        m = parent @ local(node)
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                if prim.get("mode", 4) != 4:
                    continue
                nonlocal image
                mat = doc["materials"][prim["material"]]["pbrMetallicRoughness"]["baseColorTexture"]
                p = accessor(prim["attributes"]["POSITION"]).astype(np.float64)
                p = p @ m[:3, :3].T + m[:3, 3]
                t = accessor(prim["attributes"][f"TEXCOORD_{mat.get('texCoord', 0)}"])
                idx = accessor(prim["indices"]).reshape(-1, 3) if "indices" in prim \
                    else np.arange(len(p)).reshape(-1, 3)
                base = sum(len(q) for q in pos)
                pos.append(p)
                uv.append(t)
                faces.append(idx.astype(np.uint32) + base)
                src = doc["textures"][mat["index"]]["source"]
                image = os.path.join(here, doc["images"][src]["uri"])
        for c in node.get("children", []):
            visit(c, m)

    for n in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(n, np.eye(4))
    return (np.concatenate(pos).astype(np.float32), np.concatenate(uv).astype(np.float32),
            np.concatenate(faces), image)


def psnr(a, b, mask=None):
    """PSNR in dB of two images of values in [0, 1], over `mask` (H×W) if given."""
    d = (a - b) ** 2
    if mask is not None:
        d = d[mask]
    mse = float(np.mean(d))
    return float("inf") if mse == 0 else 10 * np.log10(1.0 / mse)


def have(tool):
    return shutil.which(tool) is not None
