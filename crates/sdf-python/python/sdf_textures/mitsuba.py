"""An ``sdf`` texture for Mitsuba 3: the pattern of a texture state evaluated at every hit.

::

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")          # or scalar_rgb, cuda_ad_rgb, ...
    import sdf_textures.mitsuba
    sdf_textures.mitsuba.register()
    bsdf = {"type": "diffuse", "reflectance": {"type": "sdf", "filename": "pebble_giraffe.sdfstate"}}

or in a scene file ``<texture type="sdf" name="reflectance"><string name="filename"
value="pebble_giraffe.sdfstate"/></texture>``.

``eval`` (and ``eval_3``) give the base colour, linear RGB as Mitsuba's RGB variants expect;
``eval_1`` gives one float channel (``channel``: ``field`` by default, or ``height``,
``roughness``, ``metallic``, ``weight``), times ``scale`` plus ``offset``, so the pattern can
drive a roughness or a ``blendbsdf`` weight. Points are evaluated where they hit (``si.p``,
in world space; give ``to_world`` if the mesh was placed with one), by the closest point of the
surface the state was baked on, with no UVs.

In the JIT variants the texture hands each wavefront to the Rust evaluator (all cores, GIL
released) through numpy, so it needs Dr.Jit's *evaluated* loops and calls: ``register()``
turns symbolic loops and calls off (``evaluated=True``). Spectral variants are refused: the
texture gives RGB.
"""

import numpy as np

from . import Texture

CHANNELS = ("field", "height", "roughness", "metallic", "weight")


def _points(p):
    """A Mitsuba point (scalar or wavefront) as an N×3 float32 array."""
    a = np.asarray(p.numpy() if hasattr(p, "numpy") else p, dtype=np.float32)
    return np.ascontiguousarray(a.reshape(3, -1).T)


def register(evaluated=True):
    """Registers the ``sdf`` texture with Mitsuba for the variant set now (``mi.set_variant``).

    ``evaluated``: in JIT variants, switch Dr.Jit's loops and virtual calls to evaluated mode,
    which the texture needs (it evaluates real arrays, not a traced program).
    """
    import drjit as dr
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("sdf_textures.mitsuba.register(): call mi.set_variant(...) first")
    if "spectral" in variant or "mono" in variant:
        raise RuntimeError(
            f"the sdf texture gives RGB colour: use an RGB variant, not {variant}"
        )
    if evaluated and not variant.startswith("scalar"):
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)

    class SdfTexture(mi.Texture):
        """Mitsuba texture ``sdf``: properties ``filename`` (a .sdfstate), ``channel``,
        ``scale``, ``offset`` (for ``eval_1``) and ``to_world`` (the mesh's placement)."""

        def __init__(self, props):
            mi.Texture.__init__(self, props)
            name = str(props["filename"])
            # Relative names resolve like Mitsuba's own (the scene file's folder first).
            resolver = mi.file_resolver() if hasattr(mi, "file_resolver") else mi.Thread.thread().file_resolver()
            path = str(resolver.resolve(name))
            self.filename = path
            self.texture = Texture.load(path)
            self.channel = str(props["channel"]) if "channel" in props else "field"
            if self.channel not in CHANNELS:
                raise ValueError(
                    f"sdf texture: channel `{self.channel}`: use one of {', '.join(CHANNELS)}"
                )
            self.scale = float(props["scale"]) if "scale" in props else 1.0
            self.offset = float(props["offset"]) if "offset" in props else 0.0
            self.world_to_model = None
            if "to_world" in props:
                m = np.array(props["to_world"].matrix, dtype=np.float64).reshape(4, 4)
                self.world_to_model = np.linalg.inv(m)
            # Mean colour over the surface's vertices: what integrators that ask for a
            # texture's average (and `mean()` users) get.
            v = self.texture.evaluate(self.texture.positions)
            self._mean = v["colour"][v["hit"]].mean(axis=0) if v["hit"].any() else np.zeros(3)

        def _evaluate(self, si):
            p = _points(si.p)
            if self.world_to_model is not None:
                m = self.world_to_model
                p = (p.astype(np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
            return self.texture.evaluate(p)

        def eval(self, si, active=True):
            c = self._evaluate(si)["colour"]
            if dr.is_jit_v(mi.Float):
                c = np.ascontiguousarray(c.T)
                colour = mi.Color3f(mi.Float(c[0]), mi.Float(c[1]), mi.Float(c[2]))
            else:
                colour = mi.Color3f(float(c[0, 0]), float(c[0, 1]), float(c[0, 2]))
            return dr.select(active, colour, 0.0)

        def eval_3(self, si, active=True):
            return self.eval(si, active)

        def eval_1(self, si, active=True):
            v = self._evaluate(si)[self.channel] * np.float32(self.scale) + np.float32(self.offset)
            value = mi.Float(v) if dr.is_jit_v(mi.Float) else mi.Float(float(v[0]))
            return dr.select(active, value, 0.0)

        def mean(self):
            return float(np.mean(self._mean))

        def is_spatially_varying(self):
            return True

        def to_string(self):
            return f"SdfTexture[filename={self.filename!r}, preset={self.texture.preset!r}, channel={self.channel!r}]"

    mi.register_texture("sdf", lambda props: SdfTexture(props))
    globals()["SdfTexture"] = SdfTexture
