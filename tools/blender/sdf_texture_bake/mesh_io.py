"""The evaluated mesh out to OBJ, and a generated atlas back onto the object's mesh.

OBJ is written here rather than through an exporter add-on: one `f` line per Blender loop
triangle, in `mesh.loop_triangles` order, so triangle `t` corner `k` of the baked glTF is
loop `loop_triangles[t].loops[k]` (sdf-bake keeps the triangle order). That gives the
vertex-for-vertex mapping the atlas needs without guessing by position. Coordinates are
world space turned to glTF's +Y up (Blender x, y, z -> x, z, -y), so the baked `.glb` is a
normal glTF asset that Blender's importer puts back where the object is."""

import bmesh
import numpy as np

from .runner import BakeError

# Blender (x, y, z) -> glTF (x, z, -y).
TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


class Exported:
    """What was written, kept to read the bake back: loop index of every triangle corner
    (T, 3), and the corner positions in the file's frame (3T, 3)."""

    def __init__(self, tri_loops, corner_positions, uv_name, polygons, loops):
        self.tri_loops = tri_loops
        self.corner_positions = corner_positions
        self.uv_name = uv_name
        self.polygons = polygons
        self.loops = loops


def _array(collection, attr, width, dtype=np.float32):
    out = np.empty(len(collection) * width, dtype=dtype)
    collection.foreach_get(attr, out)
    return out.reshape(-1, width) if width > 1 else out


def write_obj(obj, depsgraph, path, use_uv):
    """Writes the evaluated mesh of `obj` (modifiers applied, world transform) to `path`.
    `use_uv`: write the active UV map as `vt`. Returns an `Exported`."""
    ob_eval = obj.evaluated_get(depsgraph)
    mesh = ob_eval.to_mesh(preserve_all_data_layers=True, depsgraph=depsgraph)
    try:
        mesh.calc_loop_triangles()
        if len(mesh.loop_triangles) == 0:
            raise BakeError(f"{obj.name} has no faces to bake onto")
        world = np.array(ob_eval.matrix_world, dtype=np.float64)
        linear = TO_Y_UP @ world[:3, :3]
        co = _array(mesh.vertices, "co", 3).astype(np.float64) @ linear.T + TO_Y_UP @ world[:3, 3]
        if not np.isfinite(co).all():
            raise BakeError(f"{obj.name} has non-finite vertex positions")
        # Normals transform by the inverse transpose; a singular matrix (zero scale) has no
        # surface to bake onto.
        if abs(np.linalg.det(world[:3, :3])) < 1e-30:
            raise BakeError(f"{obj.name} has a zero scale")
        normal_m = TO_Y_UP @ np.linalg.inv(world[:3, :3]).T
        normals = _array(mesh.corner_normals, "vector", 3).astype(np.float64) @ normal_m.T
        lengths = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(lengths > 0, normals / np.maximum(lengths, 1e-30), 0.0)
        loop_vert = _array(mesh.loops, "vertex_index", 1, np.int64)
        tri_loops = _array(mesh.loop_triangles, "loops", 3, np.int64)

        uv_name = None
        if use_uv:
            layer = mesh.uv_layers.active
            if layer is None:
                raise BakeError(f"{obj.name} has no UV map to keep: add one or generate an atlas")
            uv_name = layer.name
            uvs = _array(layer.uv, "vector", 2).astype(np.float64)
            uv_vals, uv_index = np.unique(uvs, axis=0, return_inverse=True)
        # Identical normals share one `vn`, so smooth vertices stay shared in sdf-bake's mesh.
        n_vals, n_index = np.unique(normals.round(7), axis=0, return_inverse=True)

        corners = tri_loops.reshape(-1)
        with open(path, "w", encoding="ascii") as f:
            f.write(f"# {obj.name}: evaluated mesh, world space, +Y up\n")
            np.savetxt(f, co, fmt="v %.9g %.9g %.9g")
            if use_uv:
                np.savetxt(f, uv_vals, fmt="vt %.9g %.9g")
            np.savetxt(f, n_vals, fmt="vn %.7g %.7g %.7g")
            v = loop_vert[corners] + 1
            n = n_index.reshape(-1)[corners] + 1
            if use_uv:
                t = uv_index.reshape(-1)[corners] + 1
                faces = np.stack([v, t, n], axis=1).reshape(-1, 9)
                np.savetxt(f, faces, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
            else:
                faces = np.stack([v, n], axis=1).reshape(-1, 6)
                np.savetxt(f, faces, fmt="f %d//%d %d//%d %d//%d")
        return Exported(tri_loops, co[loop_vert[corners]], uv_name, len(mesh.polygons), len(mesh.loops))
    finally:
        ob_eval.to_mesh_clear()


def corner_uvs(exported, positions, uvs):
    """Checks that the baked triangles are the exported ones, in order, and returns the
    Blender-convention (v up) UV of every exported triangle corner, (3T, 2)."""
    if len(positions) != len(exported.corner_positions):
        raise BakeError(
            f"the baked mesh has {len(positions) // 3} triangles, the exported one "
            f"{len(exported.corner_positions) // 3}: cannot carry the atlas back"
        )
    scale = max(float(np.abs(exported.corner_positions).max()), 1e-6)
    err = float(np.abs(positions - exported.corner_positions).max())
    if err > 1e-5 * scale:
        raise BakeError("the baked mesh's triangles moved or changed order: cannot carry the atlas back")
    out = np.array(uvs, dtype=np.float64)
    out[:, 1] = 1.0 - out[:, 1]  # glTF v points down, Blender's up
    return out


def check_topology(obj, exported):
    """Raises unless the object's own mesh has the exported (evaluated) mesh's corners and
    triangles: a generated atlas can only be written back then."""
    me = obj.data
    me.calc_loop_triangles()
    base_tris = _array(me.loop_triangles, "loops", 3, np.int64)
    if (
        len(me.polygons) != exported.polygons
        or len(me.loops) != exported.loops
        or not np.array_equal(base_tris, exported.tri_loops)
    ):
        raise BakeError(
            f"{obj.name}'s modifiers change its topology: apply them, or keep the UV map "
            "(a generated atlas is written to the object's own mesh)"
        )


def apply_atlas(obj, exported, uv, uv_name):
    """Writes the atlas into the UV map `uv_name` of `obj`'s own mesh (created, or replaced).

    The bake used the evaluated mesh; its corners are the object's own only when the
    modifiers keep the topology (they may move vertices). A polygon the atlas cuts (its
    triangles land in different charts, e.g. a seam along a quad's diagonal) cannot hold
    one UV per corner, so those polygons alone are split into their triangles.
    Returns the number of polygons split."""
    check_topology(obj, exported)
    me = obj.data
    tri_uv = uv.reshape(-1, 3, 2)
    loops = exported.tri_loops.reshape(-1)
    per_loop = np.zeros((len(me.loops), 2))
    per_loop[loops] = uv
    # Any corner whose triangles disagree on its UV marks its polygon as cut.
    disagree = np.abs(per_loop[loops] - uv).max(axis=1) > 1e-7
    tri_poly = _array(me.loop_triangles, "polygon_index", 1, np.int64)
    cut = np.unique(np.repeat(tri_poly, 3)[disagree])

    if len(cut) == 0:
        layer = me.uv_layers.get(uv_name) or me.uv_layers.new(name=uv_name)
        if layer is None:
            raise BakeError(f"{obj.name} has the most UV maps a mesh can hold")
        layer.uv.foreach_set("vector", per_loop.astype(np.float32).reshape(-1))
        me.uv_layers.active = layer
        me.update()
        return 0

    # Split the cut polygons with bmesh; a face layer remembers each face's polygon.
    vert_of_loop = _array(me.loops, "vertex_index", 1, np.int64)
    bm = bmesh.new()
    try:
        bm.from_mesh(me)
        orig = bm.faces.layers.int.new("sdf_bake_polygon")
        bm.faces.ensure_lookup_table()
        for face in bm.faces:
            face[orig] = face.index
        cut_set = set(int(p) for p in cut)
        bmesh.ops.triangulate(
            bm,
            faces=[bm.faces[p] for p in cut_set],
            quad_method="FIXED",  # diagonal 0-2, as Blender tessellates quads
            ngon_method="BEAUTY",  # as Blender tessellates n-gons
        )
        uv_layer = bm.loops.layers.uv.get(uv_name) or bm.loops.layers.uv.new(uv_name)
        tris_of_poly = {}
        for t, p in enumerate(tri_poly):
            if int(p) in cut_set:
                key = frozenset(int(v) for v in vert_of_loop[exported.tri_loops[t]])
                tris_of_poly[(int(p), key)] = t
        poly_start = _array(me.polygons, "loop_start", 1, np.int64)
        poly_total = _array(me.polygons, "loop_total", 1, np.int64)
        unmatched = 0
        for face in bm.faces:
            p = face[orig]
            if p in cut_set:
                t = tris_of_poly.get((p, frozenset(v.index for v in face.verts)))
                if t is None:
                    unmatched += 1
                    continue
                lookup = {int(vert_of_loop[l]): tri_uv[t][k] for k, l in enumerate(exported.tri_loops[t])}
            else:
                s, n = poly_start[p], poly_total[p]
                lookup = {int(vert_of_loop[l]): per_loop[l] for l in range(s, s + n)}
            for loop in face.loops:
                loop[uv_layer].uv = lookup[loop.vert.index]
        if unmatched:
            raise BakeError(
                f"could not split {unmatched} faces of {obj.name} along the atlas: "
                "triangulate the mesh, or keep the UV map"
            )
        bm.faces.layers.int.remove(orig)
        bm.to_mesh(me)
    finally:
        bm.free()
    me.uv_layers.active = me.uv_layers[uv_name]
    me.update()
    return len(cut)
