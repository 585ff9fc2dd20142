"""sdf_textures against the command line: the same pipeline, files, figures and messages."""

import json
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import sdf_textures as sdf
from conftest import cli_error, read_png, srgb8


def test_presets_are_the_command_lines(sdf_bake):
    p = sdf.presets()
    assert "giraffe" in p and all(p.values())
    out = subprocess.run([sdf_bake, "--list-presets"], capture_output=True, text=True, check=True)
    listed = dict(line.split("\t", 1) for line in out.stdout.strip().splitlines())
    assert list(p) == list(listed) and p == listed


def test_flat_arrays():
    m = sdf.flat("giraffe", 48, seed=3)
    assert m["colour"].shape == (48, 48, 3) and m["colour"].dtype == np.float32
    assert m["normal"].shape == (48, 48, 3)
    for k in ("field", "weight", "height", "roughness", "metallic"):
        assert m[k].shape == (48, 48) and m[k].dtype == np.float32, k
    for k in ("region", "label"):
        assert m[k].shape == (48, 48) and m[k].dtype == np.int32, k
    assert 0.0 <= m["colour"].min() and m["colour"].max() <= 1.0
    # A giraffe: several patches; the dominant region's field is 0 at its edge, negative
    # inside.
    assert len(np.unique(m["label"])) > 3
    assert m["field"].max() > -1e-3 and m["field"].min() < -0.01
    assert np.allclose(np.linalg.norm(m["normal"], axis=2), 1.0, atol=1e-4)
    again = sdf.flat("giraffe", 48, seed=3)
    assert all(np.array_equal(m[k], again[k]) for k in m), "deterministic for a seed"
    other = sdf.flat("giraffe", 48, seed=4)
    assert not np.array_equal(m["label"], other["label"])


def test_flat_matches_the_command_lines_png(sdf_bake, tmp_path):
    out = tmp_path / "g.png"
    subprocess.run([sdf_bake, "--flat", "--preset", "giraffe", "--size", "64", "--seed", "5",
                    "--set", "labels.site-spacing=0.2", "-o", str(out)], check=True)
    png = read_png(out).astype(np.int32)
    m = sdf.flat("giraffe", 64, seed=5, set={"labels.site-spacing": 0.2})
    # The CLI's 4096-step sRGB table is within one level of the exact curve.
    diff = np.abs(srgb8(m["colour"]) - png)
    assert diff.max() <= 1 and (diff == 0).mean() > 0.9


def test_tileable_wraps():
    def steps(c):
        """Mean colour step across the wrap (last column to first, last row to first) and
        between neighbouring columns inside."""
        wrap = (np.abs(c[:, 0] - c[:, -1]).mean() + np.abs(c[0] - c[-1]).mean()) / 2
        return wrap, np.abs(np.diff(c, axis=1)).mean()

    wrap, inner = steps(sdf.flat("giraffe", 96, seed=1, tileable=True)["colour"])
    assert wrap < 2.0 * inner, (wrap, inner)
    wrap_plain, _ = steps(sdf.flat("giraffe", 96, seed=1)["colour"])
    assert wrap_plain > 1.4 * wrap


def test_errors_carry_the_command_lines_messages(sdf_bake, tmp_path):
    with pytest.raises(sdf.SdfError) as e:
        sdf.flat("no-such-preset", 16)
    assert str(e.value) == cli_error([sdf_bake, "--flat", "--preset", "no-such-preset", "--size", "16",
                                      "-o", str(tmp_path / "x.png")])
    with pytest.raises(sdf.SdfError) as e:
        sdf.flat("giraffe", 16, set={"labels.no-such-key": 1})
    assert str(e.value) == cli_error([sdf_bake, "--flat", "--set", "labels.no-such-key=1",
                                      "-o", str(tmp_path / "x.png")])
    with pytest.raises(sdf.SdfError) as e:
        sdf.flat("giraffe", 0)
    assert "--size 0 is out of range" in str(e.value)
    missing = str(tmp_path / "missing.obj")
    with pytest.raises(sdf.SdfError) as e:
        sdf.bake(missing, "giraffe", str(tmp_path / "m.glb"))
    assert str(e.value) == cli_error([sdf_bake, missing, "-o", str(tmp_path / "m.glb")])
    assert not os.path.exists(tmp_path / "m.glb")
    bad = tmp_path / "bad.sdfstate"
    bad.write_bytes(b"not a texture state")
    with pytest.raises(sdf.SdfError):
        sdf.Texture.load(str(bad))
    assert issubclass(sdf.SdfError, Exception)


def test_bake_matches_the_command_line(sdf_bake, tmp_path):
    a, b = tmp_path / "py", tmp_path / "cli"
    a.mkdir()
    b.mkdir()
    report = sdf.bake("builtin:pebble", "giraffe", str(a / "p.glb"), size=128, seed=7,
                      maps=["normal", "height"])
    res = subprocess.run([sdf_bake, "builtin:pebble", "--preset", "giraffe", "-o", str(b / "p.glb"),
                          "--size", "128", "--seed", "7", "--maps", "normal,height", "--json",
                          "--quiet"], capture_output=True, text=True, check=True)
    cli = json.loads(res.stdout)
    assert set(report) - {"warnings"} == set(cli)
    for k in ("points", "regions", "triangles", "size", "samples", "coverage", "atlas", "seed", "preset"):
        assert report[k] == cli[k], k
    assert list(report["stages"]) == list(cli["stages"])
    assert {"load", "bake", "write"} <= set(report["stages"])
    assert report["seconds"] > 0 and report["points"] > 100
    # One pipeline: the same bytes.
    for name in ("p.glb", "p.sdfstate", "p_height.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert [os.path.basename(p) for p in report["outputs"]] == ["p.glb", "p.sdfstate"]


def test_bake_stats_and_warnings(tmp_path):
    # A preset's flat-only settings draw a warning on a surface (as on the command line).
    report = sdf.bake("builtin:sphere", "giraffe", str(tmp_path / "s.glb"), size=32, points=400,
                      stats=True)
    assert any(line.startswith("quality: ") for line in report["stats"])
    assert isinstance(report["warnings"], list)


@pytest.fixture(scope="module")
def texture(pebble):
    return sdf.Texture.load(str(pebble["state"]))


def test_older_states_load_with_a_note(texture, pebble, tmp_path):
    # A format-2 file is a format-3 one without its last field (the pattern revision,
    # postcard's Some(2) = 2 bytes), under version 2.
    assert texture.note is None
    data = bytearray(pebble["state"].read_bytes())
    assert data[:8] == b"SDFSTATE" and data[8:12] == (3).to_bytes(4, "little")
    assert data[-2:] == bytes([1, 2])
    old = tmp_path / "old.sdfstate"
    old.write_bytes(data[:8] + (2).to_bytes(4, "little") + data[12:-2])
    with pytest.warns(UserWarning, match="revision"):
        t = sdf.Texture.load(str(old))
    assert t.note is not None and "revision" in t.note
    p = texture.positions[:200]
    assert np.array_equal(t.evaluate(p)["label"], texture.evaluate(p)["label"])


def test_evaluate(texture):
    p = texture.positions
    assert p.ndim == 2 and p.shape[1] == 3
    v = texture.evaluate(p)
    assert v["colour"].shape == (len(p), 3) and v["hit"].dtype == np.bool_
    assert v["hit"].mean() > 0.99
    assert 0.0 <= v["colour"].min() and v["colour"].max() <= 1.0
    assert len(np.unique(v["label"][v["hit"]])) > 3
    # Row by row the same as all at once, and float64 input the same as float32.
    idx = np.array([5, 0, 17, 3])
    sub = texture.evaluate(p[idx].astype(np.float64))
    for k in v:
        assert np.array_equal(sub[k], v[k][idx]), k
    # Off the surface the closest surface point stands for a point.
    n = p - p.mean(axis=0)
    off = texture.evaluate(p + 1e-4 * n / np.linalg.norm(n, axis=1, keepdims=True))
    assert (off["label"] == v["label"]).mean() > 0.98
    bad = texture.evaluate(np.array([[np.nan, 0, 0], [np.inf, 1, 1]]))
    assert not bad["hit"].any() and (bad["label"] == -1).all() and (bad["colour"] == 0).all()
    with pytest.raises(ValueError):
        texture.evaluate(np.zeros((4, 2)))
    assert texture.preset == "giraffe" and "giraffe" in repr(texture)


def test_evaluate_releases_the_gil(texture):
    rng = np.random.default_rng(1)
    p = texture.positions
    pts = p[rng.integers(0, len(p), 600_000)] + rng.normal(0, 1e-3, (600_000, 3)).astype(np.float32)
    start = time.perf_counter()
    texture.evaluate(pts[:50_000])
    if time.perf_counter() - start < 0.002:
        pytest.skip("skipped: evaluation too quick to observe")
    done = threading.Event()

    def work():
        texture.evaluate(pts)
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    t.start()
    time.sleep(0.001)
    while not done.is_set():
        ticks += 1
        time.sleep(0.0005)
    t.join()
    # With the GIL held the loop would not run while the evaluation does.
    assert ticks >= 10, ticks
