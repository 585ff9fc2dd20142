"""Type stubs for sdf_textures (the extension module is sdf_textures._native)."""

from os import PathLike
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
MAPS: List[str]
"""Map names `bake(maps=...)` knows: basecolor, height, normal, roughness, metallic, id."""

_Path = Union[str, "PathLike[str]"]
_Set = Union[Mapping[str, Any], Sequence[str], None]

class SdfError(Exception):
    """A bad input or a failed step; the message is the one line `sdf-bake` prints."""

def presets() -> Dict[str, str]:
    """The built-in presets: name -> one-line description."""

def flat(
    preset: str = "giraffe",
    size: int = 1024,
    *,
    seed: int = 1,
    tileable: bool = False,
    set: _Set = None,
    samples: int = 1,
    evaluator: Literal["fast", "naive"] = "fast",
    allow_outside_paths: bool = False,
) -> Dict[str, npt.NDArray[Any]]:
    """A flat texture over the unit square, as `sdf-bake --flat` renders it (row 0 on top).

    Keys: ``colour`` (H×W×3 float32, linear RGB), ``field``, ``weight``, ``height``,
    ``roughness``, ``metallic`` (H×W float32), ``region``, ``label`` (H×W int32, -1 where
    none), ``normal`` (H×W×3 float32, tangent space, +Y up the image).
    ``set`` overrides preset values by dotted path: ``{"labels.site-spacing": 0.2}``.
    Raises SdfError on a bad preset, size or override.
    """

def bake(
    model: _Path,
    preset: str = "giraffe",
    output: Optional[_Path] = None,
    *,
    size: Optional[int] = None,
    points: Optional[int] = None,
    spacing: Optional[float] = None,
    seed: int = 1,
    samples: int = 1,
    uv: Literal["auto", "keep", "generate"] = "auto",
    maps: Union[str, Sequence[str], None] = None,
    set: _Set = None,
    texture: Optional[_Path] = None,
    exr: Optional[_Path] = None,
    preview: Optional[_Path] = None,
    azimuth: float = 35.0,
    elevation: float = 20.0,
    dump_graph: Optional[_Path] = None,
    allow_outside_paths: bool = False,
    stats: bool = False,
) -> Dict[str, Any]:
    """Bakes a preset onto a model exactly as `sdf-bake MODEL --preset PRESET -o OUTPUT`.

    Writes the textured ``.glb``/``.gltf`` and its ``.sdfstate`` (all files or none) and
    returns the report `sdf-bake --json` prints (model, preset, seed, inputs, outputs,
    points, regions, triangles, size, samples, coverage, atlas, stages, seconds) plus
    ``warnings`` and, with ``stats=True``, ``stats``. Raises SdfError with the command
    line's one-line message.
    """

class Texture:
    """A texture state (``.sdfstate``): the pattern on a model's surface."""

    @staticmethod
    def load(path: _Path) -> "Texture":
        """Loads and checks a ``.sdfstate`` file; raises SdfError when it is unusable."""
    @property
    def preset(self) -> str:
        """The preset the state was made with."""
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """The welded surface's vertex positions (V×3, world space)."""
    def evaluate(self, points: npt.ArrayLike) -> Dict[str, npt.NDArray[Any]]:
        """Evaluates the pattern at N points (N×3, world space; the closest surface point
        stands for each).

        Keys: ``colour`` (N×3 float32, linear RGB), ``field``, ``weight``, ``height``,
        ``roughness``, ``metallic`` (N float32), ``region``, ``label`` (N int32, -1 where
        none), ``hit`` (N bool). Runs on all cores with the GIL released.
        """
