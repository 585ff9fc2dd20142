"""Smooth signed distance field textures (after Choy 2016) for Python.

Flat textures as numpy arrays, bakes onto models through the same pipeline as the
``sdf-bake`` command line, and texture states evaluated at arrays of points::

    import sdf_textures as sdf
    maps = sdf.flat("giraffe", 256, seed=3)            # dict of H×W(×3) float32 arrays
    report = sdf.bake("builtin:pebble", "giraffe", "pebble.glb", size=1024)
    tex = sdf.Texture.load("pebble.sdfstate")
    values = tex.evaluate(points)                      # N×3 in, arrays and a hit mask out

``sdf_textures.mitsuba.register()`` adds an ``sdf`` texture to Mitsuba 3.
"""

from ._native import MAPS, SdfError, Texture, __version__, bake, flat, presets

__all__ = ["MAPS", "SdfError", "Texture", "__version__", "bake", "flat", "presets"]
