"""Reads what the add-on needs from a baked GLB: the material's images, and the triangles'
positions and texture coordinates in file order (to carry a generated atlas back to the
Blender mesh corner by corner)."""

import json
import struct

import numpy as np

from .runner import BakeError

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


class Glb:
    def __init__(self, path):
        with open(path, "rb") as f:
            data = f.read()
        if len(data) < 20 or data[:4] != b"glTF":
            raise BakeError(f"{path} is not a GLB file")
        self.path = path
        self.json = None
        self.bin = b""
        pos = 12
        while pos + 8 <= len(data):
            length, kind = struct.unpack_from("<II", data, pos)
            chunk = data[pos + 8 : pos + 8 + length]
            if kind == 0x4E4F534A:
                self.json = json.loads(chunk.decode("utf-8"))
            elif kind == 0x004E4942:
                self.bin = chunk
            pos += 8 + length
        if self.json is None:
            raise BakeError(f"{path} has no JSON chunk")

    def _view(self, index):
        view = self.json["bufferViews"][index]
        start = view.get("byteOffset", 0)
        return view, self.bin[start : start + view["byteLength"]]

    def accessor(self, index):
        """An accessor as an (count, width) array; normalised integers become floats."""
        acc = self.json["accessors"][index]
        dtype = np.dtype(_COMPONENTS[acc["componentType"]])
        width = _WIDTH[acc["type"]]
        view, data = self._view(acc["bufferView"])
        stride = view.get("byteStride") or dtype.itemsize * width
        offset = acc.get("byteOffset", 0)
        count = acc["count"]
        rows = np.ndarray(
            (count, width), dtype=dtype, buffer=data, offset=offset, strides=(stride, dtype.itemsize)
        ).copy()
        if acc.get("normalized"):
            rows = rows.astype(np.float64) / np.iinfo(dtype).max
        return rows

    def image_bytes(self, texture_index):
        """Encoded bytes and MIME type of a texture's image."""
        image = self.json["images"][self.json["textures"][texture_index]["source"]]
        if "bufferView" not in image:
            raise BakeError(f"{self.path}: image {image.get('uri', '?')} is not embedded")
        return self._view(image["bufferView"])[1], image.get("mimeType", "image/png")

    def material(self):
        """The first material: the bake gives every material the same textures."""
        materials = self.json.get("materials") or []
        if not materials:
            raise BakeError(f"{self.path} has no material")
        return materials[0]

    def triangles(self, texcoord):
        """Positions (3T, 3) and the TEXCOORD_<texcoord> (3T, 2) of every triangle corner,
        primitives in file order (the export writes one mesh)."""
        positions, uvs = [], []
        for mesh in self.json.get("meshes", []):
            for prim in mesh["primitives"]:
                if prim.get("mode", 4) != 4:
                    continue
                attrs = prim["attributes"]
                key = f"TEXCOORD_{texcoord}"
                if key not in attrs:
                    raise BakeError(f"{self.path}: the baked mesh has no {key}")
                pos = self.accessor(attrs["POSITION"])
                uv = self.accessor(attrs[key])
                if "indices" in prim:
                    idx = self.accessor(prim["indices"]).reshape(-1).astype(np.int64)
                else:
                    idx = np.arange(len(pos))
                positions.append(pos[idx])
                uvs.append(uv[idx])
        if not positions:
            raise BakeError(f"{self.path} has no triangles")
        return np.concatenate(positions), np.concatenate(uvs)
