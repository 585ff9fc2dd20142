"""The `sdf` texture in Mitsuba 3: against the baked bitmap and against sdf-view's reference.

Three renders of the baked pebble at the camera `sdf-view render --print-camera` reports:

1. Mitsuba, path tracing, the baked base-colour PNG through the glTF's UVs (`bitmap`);
2. Mitsuba, path tracing, the same scene with the `sdf` texture (pattern at every hit);
3. Mitsuba, `aov` albedo with the `sdf` texture, against `sdf-view render --reference
   --aov albedo` (sdf-view's own evaluation at every hit, same camera, box-filtered).

1 and 2 share everything but the texture (same sampler seed and spp, no Russian roulette,
so the paths are the same and only the albedo along them differs): PSNR ≥ 40 dB. 3 compares
first-hit base colour with no lighting, the one quantity both renderers define the same way
(their lights, BSDF conventions and tone maps differ): PSNR ≥ 35 dB. PSNRs are over the
model's pixels, on clamped sRGB values as `sdf-view compare` computes them.
"""

import glob
import os
import re
import subprocess

import numpy as np
import pytest

from conftest import psnr, read_gltf

mi = pytest.importorskip("mitsuba", reason="skipped: mitsuba is not installed (pip install mitsuba)")
import drjit as dr  # noqa: E402  (comes with mitsuba)

import sdf_textures as sdf  # noqa: E402
import sdf_textures.mitsuba  # noqa: E402
from sdf_textures.mitsuba import _points  # noqa: E402

W = H = 128
SPP = 8


def llvm_usable():
    """Dr.Jit's LLVM backend needs LLVM ≥ 16 (older ones abort the process on its kernels)."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return True
    names = []
    for d in ("/usr/lib", "/usr/lib64", "/usr/lib/x86_64-linux-gnu", "/usr/local/lib"):
        names += glob.glob(os.path.join(d, "libLLVM*.so*"))
    versions = [int(m.group(1)) for n in names
                for m in [re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(n))] if m]
    return any(v >= 16 for v in versions)


def set_variant(name):
    if name.startswith("llvm") and not llvm_usable():
        pytest.skip("skipped: Dr.Jit's LLVM backend needs libLLVM 16 or newer (apt-get install libllvm19)")
    try:
        mi.set_variant(name)
    except Exception as e:  # e.g. no LLVM library for the JIT
        pytest.skip(f"skipped: Mitsuba variant {name} unavailable ({e})")
    sdf_textures.mitsuba.register()


def srgb(x):
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


@pytest.fixture(scope="module")
def camera_and_reference(pebble, sdf_view, tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "reference.exr"
    res = subprocess.run([sdf_view, "render", str(pebble["gltf"]), "--reference", str(pebble["state"]),
                          "--aov", "albedo", "--print-camera", "-o", str(out), "--width", str(W),
                          "--height", str(H), "--spp", "1", "--quiet"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    cam = dict(re.findall(r"--([a-z-]+) (\S+)", res.stdout))
    vec = lambda s: [float(c) for c in s.split(",")]  # noqa: E731
    camera = {"origin": vec(cam["look-from"]), "target": vec(cam["look-at"]), "up": vec(cam["up"]),
              "fov": float(cam["fov"])}
    return camera, out


def sensor(camera, spp, seed=0):
    return {
        "type": "perspective",
        "fov": camera["fov"],
        "fov_axis": "y",
        "to_world": mi.ScalarTransform4f().look_at(origin=camera["origin"], target=camera["target"],
                                                   up=camera["up"]),
        "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
    }


def mesh_file(pebble, tmp_path):
    """The baked glTF's triangles with its base-colour UVs, as a PLY Mitsuba reads."""
    pos, uv, faces, image = read_gltf(pebble["gltf"])
    m = mi.Mesh("pebble", len(pos), len(faces), has_vertex_normals=False, has_vertex_texcoords=True)
    params = mi.traverse(m)
    # The buffers' own types: dynamic arrays in every variant, scalar_rgb too.
    for key, values in (("vertex_positions", pos), ("vertex_texcoords", uv), ("faces", faces)):
        params[key] = type(params[key])(values.ravel())
    params.update()
    path = str(tmp_path / "pebble.ply")
    m.write_ply(path)
    return path, image


def first_hits(scene):
    """One ray through each pixel centre of the scene's sensor: the hit record and the ray."""
    sensor = scene.sensors()[0]
    x, y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    film = mi.Point2f(mi.Float(x.ravel().astype(np.float32) / W), mi.Float(y.ravel().astype(np.float32) / H))
    ray, _ = sensor.sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
    return scene.ray_intersect(ray), ray


def image(values):
    """A Dr.Jit colour over the pixels as an H×W×3 array."""
    return np.array(values).reshape(3, H, W).transpose(1, 2, 0) if np.array(values).shape[0] == 3 \
        else np.array(values).reshape(H, W, 3)


def centre_albedo(scene):
    """First-hit base colour at every pixel centre (0 where the ray misses), through the
    BSDF as Mitsuba's albedo AOV asks it."""
    si, ray = first_hits(scene)
    valid = si.is_valid()
    albedo = dr.select(valid, si.bsdf(ray).eval_diffuse_reflectance(si, valid), 0.0)
    return image(albedo), np.array(valid).reshape(H, W)


def render(scene_dict, spp):
    img = mi.render(mi.load_dict(scene_dict), spp=spp)
    return np.array(img)[..., :3]


def test_scalar_variant_matches_direct_evaluation(pebble):
    set_variant("scalar_rgb")
    tex = mi.load_dict({"type": "sdf", "filename": str(pebble["state"])})
    field = mi.load_dict({"type": "sdf", "filename": str(pebble["state"]), "channel": "roughness"})
    direct = sdf.Texture.load(str(pebble["state"]))
    pts = direct.positions[::97][:20]
    want = direct.evaluate(pts)
    for i, p in enumerate(pts):
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.p = mi.Point3f(*map(float, p))
        assert np.allclose(np.array(tex.eval(si)), want["colour"][i], atol=1e-6)
        assert abs(float(tex.eval_1(si)) - float(want["field"][i])) < 1e-6
        assert abs(float(field.eval_1(si)) - float(want["roughness"][i])) < 1e-6
    assert 0.0 < tex.mean() < 1.0 and "giraffe" in str(tex)


def test_scalar_render_runs(pebble, camera_and_reference, tmp_path):
    set_variant("scalar_rgb")
    camera, _ = camera_and_reference
    ply, _ = mesh_file(pebble, tmp_path)
    img = mi.render(mi.load_dict({
        "type": "scene",
        "integrator": {"type": "aov", "aovs": "albedo:albedo"},
        "sensor": dict(sensor(camera, 1), film={"type": "hdrfilm", "width": 24, "height": 24,
                                                "rfilter": {"type": "box"}, "pixel_format": "rgb"}),
        "model": {"type": "ply", "filename": ply,
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "sdf", "filename": str(pebble["state"])}}},
    }), spp=1)
    a = np.array(img)[..., :3]
    assert a.shape == (24, 24, 3) and a.max() > 0.05 and len(np.unique(a.reshape(-1, 3), axis=0)) > 20


@pytest.fixture(scope="module")
def llvm_renders(pebble, camera_and_reference, tmp_path_factory):
    set_variant("llvm_ad_rgb")
    camera, reference = camera_and_reference
    tmp = tmp_path_factory.mktemp("mitsuba")
    ply, image = mesh_file(pebble, tmp)

    def scene(reflectance, integrator):
        return {
            "type": "scene",
            "integrator": integrator,
            "sensor": sensor(camera, SPP),
            "env": {"type": "constant", "radiance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}},
            "sun": {"type": "directional", "direction": [-0.4, -1.0, -0.5],
                    "irradiance": {"type": "rgb", "value": [2.5, 2.5, 2.5]}},
            "model": {"type": "ply", "filename": ply,
                      "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}},
        }

    # raw=False: the PNG holds sRGB values, decoded to linear as the glTF says.
    bitmap = {"type": "bitmap", "filename": image, "filter_type": "bilinear", "raw": False,
              "wrap_mode": "clamp"}
    plugin = {"type": "sdf", "filename": str(pebble["state"])}
    path = {"type": "path", "max_depth": 3, "rr_depth": 100}
    plugin_albedo, hit = centre_albedo(mi.load_dict(scene(plugin, path)))
    out = {
        "bitmap": render(scene(bitmap, path), SPP),
        "plugin": render(scene(plugin, path), SPP),
        "plugin_albedo": plugin_albedo,
        "hit": hit,
        "reference": np.array(mi.Bitmap(str(reference)).convert(
            mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False))[..., :3],
    }
    # Side by side for a person to look at: bitmap, plugin (path traced); plugin albedo, sdf-view's.
    sheet = np.concatenate([np.concatenate([out["bitmap"], out["plugin"]], axis=1),
                            np.concatenate([out["plugin_albedo"], out["reference"]], axis=1)], axis=0)
    mi.util.write_bitmap(str(tmp / "renders.png"), sheet.astype(np.float32), write_async=False)
    print(f"renders: {tmp / 'renders.png'}")
    return out


def test_llvm_bitmap_and_plugin_agree(llvm_renders):
    r = llvm_renders
    model = r["hit"]
    assert 0.1 < model.mean() < 0.9, "the model fills part of the frame"
    value = psnr(srgb(r["bitmap"]), srgb(r["plugin"]), model)
    print(f"Mitsuba path tracing, bitmap vs sdf plugin: PSNR {value:.2f} dB over {model.sum()} px")
    assert value >= 40.0


def test_llvm_plugin_matches_sdf_view_reference(llvm_renders):
    r = llvm_renders
    model = r["hit"] | (r["reference"].max(axis=2) > 0)
    value = psnr(srgb(r["plugin_albedo"]), srgb(r["reference"]), model)
    print(f"albedo, Mitsuba sdf plugin vs sdf-view --reference: PSNR {value:.2f} dB over {model.sum()} px")
    assert value >= 35.0
    # The pattern shows: many colours, not a flat fill.
    assert r["plugin_albedo"][model].std(axis=0).max() > 0.05


def test_llvm_eval_1_drives_a_blend(pebble, camera_and_reference):
    set_variant("llvm_ad_rgb")
    camera, _ = camera_and_reference
    # White along the patch edges (field 0), black deep inside (field <= -0.025): the blend
    # weight is clamp(-40 field) from eval_1.
    weight = {"type": "sdf", "filename": str(pebble["state"]), "channel": "field", "scale": -40.0}
    scene = mi.load_dict({
        "type": "scene",
        "sensor": sensor(camera, 1),
        "model": {"type": "ply", "filename": mesh_file(pebble, pebble["dir"])[0],
                  "bsdf": {"type": "blendbsdf", "weight": weight,
                           "bsdf_0": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1, 1, 1]}},
                           "bsdf_1": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}}},
    })
    si, ray = first_hits(scene)
    valid = np.array(si.is_valid())
    ctx = mi.BSDFContext()
    si.wi = mi.Vector3f(0, 0, 1)
    value = np.array(si.bsdf(ray).eval(ctx, si, mi.Vector3f(0, 0, 1), si.is_valid()))[0] * np.pi
    field = sdf.Texture.load(str(pebble["state"])).evaluate(_points(si.p))["field"]
    want = 1.0 - np.clip(-40.0 * field, 0.0, 1.0)
    assert valid.mean() > 0.1
    assert np.abs(value[valid] - want[valid]).max() < 1e-4
    assert (want[valid] > 0.9).mean() > 0.02 and (want[valid] < 0.5).mean() > 0.1
