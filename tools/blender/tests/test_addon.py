"""Headless tests of the Blender add-on with the `bpy` wheel: install from the built zip,
bake onto a UV sphere (generated atlas) and Suzanne (its own UVs, through a modifier),
check nodes, images, UVs, undo and errors, cross-check a Cycles render with sdf-view on the
same baked glTF and camera, and read the baked .glb back with Blender's glTF importer.

Run: target/bpy-venv/bin/python tools/blender/tests/test_addon.py [-v]
Binaries: SDF_BAKE and SDF_VIEW, else target/release/{sdf-bake,sdf-view}.
Renders and their comparison go to target/blender/renders (SDF_BLENDER_RENDERS overrides).
"""
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
BAKE = Path(os.environ.get("SDF_BAKE", ROOT / "target/release/sdf-bake"))
VIEW = Path(os.environ.get("SDF_VIEW", ROOT / "target/release/sdf-view"))
RENDERS = Path(os.environ.get("SDF_BLENDER_RENDERS", ROOT / "target/blender/renders"))
MODELS = ROOT.parent / "shared" / "models"  # public test models, outside the repository

# A private Blender user folder: installing the extension must not touch ~/.config. It has
# to be set before bpy starts.
USER = tempfile.mkdtemp(prefix="sdf-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = USER

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402
from mathutils.kdtree import KDTree  # noqa: E402

sys.path.insert(0, str(ROOT / "tools/blender"))
import build  # noqa: E402

MODULE = "bl_ext.user_default.sdf_texture_bake"

# Cycles against sdf-view, albedo-like (emission of the base colour, black background):
# what the threshold allows for is edge anti-aliasing from two different sets of jittered
# samples, and bilinear lookups (Cycles) against sdf-view's filtered ones, on 8-bit output.
MIN_OBJECT_PSNR = 30.0
SPP = int(os.environ.get("SDF_BLENDER_SPP", 32))


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed:\n{r.stderr}")
    return r.stdout + r.stderr


def image_hash(img):
    px = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(px)
    return hashlib.sha1(px.tobytes()).hexdigest()


def printed(func):
    """func's result and what it printed to the process's stdout (Blender prints reports
    that do not raise, warnings among them, from C)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as f:
        os.dup2(f.fileno(), 1)
        try:
            result = func()
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        f.seek(0)
        return result, f.read().decode("utf-8", "replace")


def linked_from(socket):
    return socket.links[0].from_node if socket.is_linked else None


def new_scene():
    """An empty file (the extension stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True)


def corner_table(obj, uv_name):
    """World positions and UVs of every triangle corner of obj's evaluated mesh."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    me.calc_loop_triangles()
    layer = me.uv_layers[uv_name]
    pos, uv = [], []
    for tri in me.loop_triangles:
        for l in tri.loops:
            pos.append(ev.matrix_world @ me.vertices[me.loops[l].vertex_index].co)
            uv.append(tuple(layer.uv[l].vector))
    ev.to_mesh_clear()
    return np.array(pos), np.array(uv)


def max_uv_difference(a, b):
    """For each triangle corner of table `b`, the corner of `a` at the same position in a
    triangle with the same centroid; largest UV difference (tables from corner_table)."""
    pa, ua = a
    pb, ub = b
    tree = KDTree(len(pa) // 3)
    for t in range(len(pa) // 3):
        tree.insert(Vector(pa[3 * t : 3 * t + 3].mean(axis=0)), t)
    tree.balance()
    worst = 0.0
    scale = float(np.abs(pa).max())
    for t in range(len(pb) // 3):
        _, ta, dist = tree.find(Vector(pb[3 * t : 3 * t + 3].mean(axis=0)))
        assert dist < 1e-4 * scale, f"triangle {t} has no counterpart ({dist})"
        for k in range(3):
            d = np.linalg.norm(pa[3 * ta : 3 * ta + 3] - pb[3 * t + k], axis=1)
            j = int(d.argmin())
            assert d[j] < 1e-4 * scale
            worst = max(worst, float(np.abs(ua[3 * ta + j] - ub[3 * t + k]).max()))
    return worst


class AddonTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        for exe in (BAKE, VIEW):
            if not exe.is_file():
                raise unittest.SkipTest(f"skipped: {exe} absent (cargo build --release -p sdf-bake -p sdf-view)")
        cls.tmp = Path(tempfile.mkdtemp(prefix="sdf-blender-test-"))
        cls.zip = build.build(cls.tmp / "sdf_texture_bake.zip")
        r = bpy.ops.extensions.package_install_files(
            repo="user_default", filepath=str(cls.zip), enable_on_install=True
        )
        assert r == {"FINISHED"}, r
        bpy.context.preferences.addons[MODULE].preferences.binary = str(BAKE)
        RENDERS.mkdir(parents=True, exist_ok=True)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)
        shutil.rmtree(USER, ignore_errors=True)

    def setUp(self):
        new_scene()
        # read_homefile resets the preferences' add-on settings only on factory startup;
        # set the binary again anyway.
        bpy.context.preferences.addons[MODULE].preferences.binary = str(BAKE)

    def save(self, name):
        folder = self.tmp / name
        folder.mkdir(exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(folder / f"{name}.blend"))
        return folder

    def reopen(self):
        path = bpy.data.filepath
        bpy.ops.wm.save_mainfile()
        bpy.ops.wm.open_mainfile(filepath=path)

    def sphere(self):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0, location=(0.3, -0.2, 0.5))
        obj = bpy.context.active_object
        obj.name = "Sphere"
        obj.rotation_euler = (0.3, 0.0, 0.4)
        obj.scale = (1.2, 1.0, 0.8)
        bpy.ops.object.shade_smooth()
        s = obj.sdf_bake
        s.preset, s.size, s.uv_mode, s.samples = "leopard", 256, "GENERATE", 2
        s.density, s.points = "POINTS", 3000  # a quick relaxation
        s.map_height = True
        return obj

    def suzanne(self):
        bpy.ops.mesh.primitive_monkey_add(size=2.0)
        obj = bpy.context.active_object
        obj.name = "Suzanne"
        obj.rotation_euler = (0.0, 0.0, math.radians(20))
        mod = obj.modifiers.new("Subdivision", "SUBSURF")
        # The bake sees the viewport's evaluation: render at the same level, so Cycles
        # draws the surface that was baked.
        mod.levels = mod.render_levels = 1
        bpy.ops.object.shade_smooth()
        s = obj.sdf_bake
        s.preset, s.size, s.uv_mode, s.samples = "giraffe", 512, "KEEP", 2
        s.density, s.points = "POINTS", 4000
        return obj

    def bake(self):
        return bpy.ops.object.sdf_texture_bake()

    def check_material(self, obj, uv_name, maps):
        mats = [slot.material for slot in obj.material_slots]
        self.assertEqual(len(mats), 1)
        tree = mats[0].node_tree
        names = [n.name for n in tree.nodes]
        for n in set(names):
            self.assertEqual(names.count(n), 1, f"duplicate node {n}")
        bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
        base = linked_from(bsdf.inputs["Base Color"])
        self.assertEqual(base.name, "SDF Base Color")
        self.assertEqual(base.image.colorspace_settings.name, "sRGB")
        uv = linked_from(base.inputs["Vector"])
        self.assertEqual((uv.bl_idname, uv.uv_map), ("ShaderNodeUVMap", uv_name))
        nmap = linked_from(bsdf.inputs["Normal"])
        self.assertEqual((nmap.bl_idname, nmap.space, nmap.uv_map), ("ShaderNodeNormalMap", "TANGENT", uv_name))
        nimg = linked_from(nmap.inputs["Color"])
        self.assertEqual(nimg.image.colorspace_settings.name, "Non-Color")
        sep = linked_from(bsdf.inputs["Roughness"])
        self.assertEqual(sep.bl_idname, "ShaderNodeSeparateColor")
        self.assertEqual(bsdf.inputs["Roughness"].links[0].from_socket.name, "Green")
        self.assertEqual(bsdf.inputs["Metallic"].links[0].from_socket.name, "Blue")
        mr = linked_from(sep.inputs["Color"])
        self.assertEqual(mr.image.colorspace_settings.name, "Non-Color")
        for node in (base, nimg, mr):
            self.assertEqual(linked_from(node.inputs["Vector"]).name, uv.name)
            self.assertEqual(tuple(node.image.size), (obj.sdf_bake.size, obj.sdf_bake.size))
        images = sorted(i.name for i in bpy.data.images if " SDF " in i.name)
        self.assertEqual(images, sorted(f"{obj.name} SDF {m}" for m in maps))
        return tree

    # --- tests ---

    def test_zip_is_what_blender_builds(self):
        # Blender's own extension tool (bl_pkg's blender_ext.py, in the wheel): it validates
        # the manifest more strictly than installing does (lengths, punctuation), and its
        # `build` gives the reference zip.
        tool = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core/bl_pkg/cli/blender_ext.py"
        if not tool.is_file():
            self.skipTest(f"{tool} absent")
        out = run([sys.executable, tool, "validate", self.zip])
        self.assertIn("Success", out)
        ref_dir = self.tmp / "reference"
        ref_dir.mkdir()
        run([sys.executable, tool, "build", "--source-dir", build.PACKAGE, "--output-dir", ref_dir])
        (ref,) = ref_dir.glob("*.zip")
        self.assertEqual(ref.name, build.default_output().name)
        with zipfile.ZipFile(ref) as a, zipfile.ZipFile(self.zip) as b:
            self.assertEqual(sorted(a.namelist()), sorted(b.namelist()))
            for name in a.namelist():
                self.assertEqual(a.read(name), b.read(name), name)

    def test_sphere_generated_atlas(self):
        folder = self.save("sphere")
        obj = self.sphere()
        self.assertEqual(self.bake(), {"FINISHED"})
        me = obj.data
        self.assertIn("SDF Atlas", me.uv_layers)
        self.assertEqual(me.uv_layers.active.name, "SDF Atlas")
        tree = self.check_material(obj, "SDF Atlas", ["basecolor", "normal", "metallicRoughness", "height"])
        self.assertEqual(tree.nodes["SDF Height"].image.colorspace_settings.name, "Non-Color")
        for key in ("basecolor", "normal", "metallicRoughness", "height"):
            img = tree.nodes.get(f"SDF {'Base Color' if key == 'basecolor' else {'normal': 'Normal', 'metallicRoughness': 'Metallic Roughness', 'height': 'Height'}[key]}").image
            self.assertFalse(img.packed_file)
            self.assertTrue(img.filepath.startswith("//sdf_textures/"), img.filepath)
            self.assertTrue((folder / "sdf_textures" / f"Sphere_{key}.png").is_file())
        glb = folder / "sdf_textures" / "Sphere.glb"
        self.assertTrue(glb.is_file())
        # Atlas charts are disjoint: every UV inside [0, 1].
        uv = np.empty(len(me.loops) * 2, dtype=np.float32)
        me.uv_layers["SDF Atlas"].uv.foreach_get("vector", uv)
        self.assertTrue(((uv >= 0) & (uv <= 1)).all())

        # The atlas matches the baked glTF corner for corner (Blender's importer reads it).
        ours = corner_table(obj, "SDF Atlas")
        imported = self.import_glb(glb)
        self.assertLess(max_uv_difference(ours, imported), 1e-5)

        # Baking again replaces, does not add.
        before = {n.name for n in tree.nodes}
        hashes = {i.name: image_hash(i) for i in bpy.data.images if " SDF " in i.name}
        n_images, n_uv = len(bpy.data.images), len(me.uv_layers)
        obj.sdf_bake.seed = 7
        bpy.context.view_layer.objects.active = obj
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertEqual({n.name for n in tree.nodes}, before)
        self.assertEqual((len(bpy.data.images), len(me.uv_layers)), (n_images, n_uv))
        changed = [n for n, h in hashes.items() if image_hash(bpy.data.images[n]) != h]
        self.assertIn("Sphere SDF basecolor", changed)

        # Without the height map, its node and link go too.
        obj.sdf_bake.map_height = False
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertNotIn("SDF Height", tree.nodes)

        # Saved and opened again, the material finds its images beside the .blend.
        self.reopen()
        node = bpy.data.materials["Sphere SDF"].node_tree.nodes["SDF Base Color"]
        self.assertEqual(tuple(node.image.size), (256, 256))
        self.assertFalse(node.image.packed_file)

    def test_suzanne_keeps_uvs_packed(self):
        obj = self.suzanne()  # unsaved file: the images are packed
        uv_before = np.empty(len(obj.data.loops) * 2, dtype=np.float32)
        obj.data.uv_layers["UVMap"].uv.foreach_get("vector", uv_before)
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertEqual(list(obj.data.uv_layers.keys()), ["UVMap"])
        uv_after = np.empty_like(uv_before)
        obj.data.uv_layers["UVMap"].uv.foreach_get("vector", uv_after)
        self.assertTrue(np.array_equal(uv_before, uv_after))
        tree = self.check_material(obj, "UVMap", ["basecolor", "normal", "metallicRoughness"])
        for node in tree.nodes:
            if node.bl_idname == "ShaderNodeTexImage":
                self.assertTrue(node.image.packed_file, node.name)
        # The same mesh and settings bake the same texels. (Not so across new primitives:
        # Blender's UV sphere operator orders its loops differently from call to call.)
        first = image_hash(bpy.data.images["Suzanne SDF basecolor"])
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertEqual(image_hash(bpy.data.images["Suzanne SDF basecolor"]), first)
        # Packed images travel with the file.
        bpy.ops.wm.save_as_mainfile(filepath=str(self.tmp / "packed.blend"))
        self.reopen()
        for name in ("basecolor", "normal", "metallicRoughness"):
            img = bpy.data.images[f"Suzanne SDF {name}"]
            self.assertTrue(img.packed_file)
            self.assertEqual(tuple(img.size), (512, 512))

    def test_panel_and_preferences_draw(self):
        # Headless Blender draws no interface: the panel's draw runs on a recording layout,
        # which checks every property and operator it names exists.
        test = self

        class Layout:
            use_property_split = False

            def __init__(self):
                self.props = []

            def prop(self, data, name, **kw):
                test.assertIn(name, data.bl_rna.properties.keys())
                self.props.append(name)

            def operator(self, idname, **kw):
                mod, name = idname.split(".")
                test.assertTrue(hasattr(getattr(bpy.ops, mod), name), idname)
                self.props.append(idname)

            def label(self, **kw):
                self.props.append(kw.get("text"))

            def column(self, **kw):
                return self

        panel = bpy.types.Panel.bl_rna_get_subclass_py("SDF_PT_bake")
        obj = self.sphere()
        s = obj.sdf_bake
        for source, density, uv in [("BUILTIN", "PRESET", "AUTO"), ("FILE", "POINTS", "KEEP"), ("BUILTIN", "SPACING", "GENERATE")]:
            s.preset_source, s.density, s.uv_mode = source, density, uv
            drawn = type("P", (), {"layout": Layout()})()
            panel.draw(drawn, bpy.context)
            props = drawn.layout.props
            self.assertIn("preset" if source == "BUILTIN" else "preset_file", props)
            self.assertEqual("points" in props, density == "POINTS")
            self.assertEqual("spacing" in props, density == "SPACING")
            self.assertEqual("atlas_name" in props, uv != "KEEP")
            self.assertIn("object.sdf_texture_bake", props)
        prefs = bpy.context.preferences.addons[MODULE].preferences
        prefs_cls = bpy.types.AddonPreferences.bl_rna_get_subclass_py("SDF_AddonPreferences")
        drawn = type("P", (), {"layout": Layout(), "bl_rna": prefs.bl_rna, "binary": prefs.binary})()
        prefs_cls.draw(drawn, bpy.context)
        self.assertIn(f"Using {os.path.abspath(BAKE)}", drawn.layout.props)
        # The preset field's search offers every built-in, as the binary lists them.
        search = sys.modules[MODULE]._search_presets
        listed = [line.split("\t")[0].split()[0] for line in run([BAKE, "--list-presets"]).splitlines() if line.strip()]
        self.assertGreater(len(listed), 20)
        self.assertEqual(search(s, bpy.context, ""), listed)
        self.assertEqual(search(s, bpy.context, "leop"), ["leopard"])

    def test_preset_file_and_shared_material(self):
        preset = self.tmp / "my-zebra.toml"
        preset.write_text(run([BAKE, "--preset", "zebra", "--print-preset"]))
        obj = self.sphere()
        s = obj.sdf_bake
        s.preset_source, s.preset_file, s.size, s.points = "FILE", str(preset), 64, 500
        self.assertEqual(self.bake(), {"FINISHED"})
        # A second object using the same material: baking it says the first shows it too.
        mat = obj.material_slots[0].material
        bpy.ops.mesh.primitive_cube_add(location=(4, 0, 0))
        cube = bpy.context.active_object
        cube.data.materials.append(mat)
        cube.sdf_bake.size, cube.sdf_bake.uv_mode, cube.sdf_bake.density, cube.sdf_bake.points = 64, "GENERATE", "POINTS", 500
        result, out = printed(self.bake)
        self.assertEqual(result, {"FINISHED"})
        self.assertIn(f"material {mat.name} is shared with 1 other object(s) (Sphere...)", out)

    def test_subdivision_levels_warning(self):
        obj = self.suzanne()
        obj.modifiers["Subdivision"].render_levels = 2
        result, out = printed(self.bake)
        self.assertEqual(result, {"FINISHED"})
        self.assertIn("Subdivision: viewport level 1, render level 2; the bake follows the viewport", out)
        # Invoked as from the button, without a window: it bakes in the foreground.
        self.assertEqual(bpy.ops.object.sdf_texture_bake("INVOKE_DEFAULT"), {"FINISHED"})

    def test_undo(self):
        # The operator changes the file only after every check has passed, and returns
        # FINISHED then: one undo step with {'UNDO'} (CANCELLED leaves no change to undo).
        op = bpy.types.Operator.bl_rna_get_subclass_py("OBJECT_OT_sdf_texture_bake")
        self.assertEqual(set(op.bl_options), {"REGISTER", "UNDO"})
        if not bpy.ops.ed.undo.poll():
            print("\nskipped: undo needs a window, which bpy in background mode has not", file=sys.stderr)
            return
        obj = self.sphere()
        bpy.ops.ed.undo_push(message="before bake")
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertIn("SDF Atlas", bpy.data.objects["Sphere"].data.uv_layers)
        bpy.ops.ed.undo()
        obj = bpy.data.objects["Sphere"]
        self.assertNotIn("SDF Atlas", obj.data.uv_layers)
        self.assertEqual(len(obj.material_slots), 0)

    def test_errors_are_one_line(self):
        obj = self.sphere()
        prefs = bpy.context.preferences.addons[MODULE].preferences
        bad = self.tmp / "bad.toml"
        bad.write_text("[labels\nstrategy = 3\n")

        def bad_preset():
            obj.sdf_bake.preset_source, obj.sdf_bake.preset_file = "FILE", str(bad)
        cases = [
            (lambda: setattr(prefs, "binary", str(self.tmp / "nowhere" / "sdf-bake")), "sdf-bake not found"),
            (lambda: setattr(obj.sdf_bake, "preset", "no-such-preset"), "unknown preset 'no-such-preset'"),
            (lambda: setattr(obj.sdf_bake, "size", 100000), None),  # clamped by the property
            (bad_preset, "unclosed table"),  # sdf-bake's own message
        ]
        for change, expect in cases:
            prefs.binary = str(BAKE)
            obj.sdf_bake.preset, obj.sdf_bake.size, obj.sdf_bake.preset_source = "leopard", 64, "BUILTIN"
            change()
            if expect is None:
                self.assertEqual(obj.sdf_bake.size, 16384)
                continue
            with self.assertRaises(RuntimeError) as ctx:
                self.bake()
            msg = str(ctx.exception).strip()
            self.assertIn(expect, msg)
            self.assertNotIn("Traceback", msg)
            self.assertEqual(len(msg.splitlines()), 1, msg)
            self.assertEqual(len(obj.material_slots), 0)
            self.assertNotIn("SDF Atlas", obj.data.uv_layers)

        # A generated atlas cannot go back through a modifier that changes the topology.
        prefs.binary = str(BAKE)
        obj.sdf_bake.preset_source = "BUILTIN"
        obj.modifiers.new("Subdivision", "SUBSURF")
        with self.assertRaises(RuntimeError) as ctx:
            self.bake()
        self.assertIn("modifiers change its topology", str(ctx.exception))

    def test_quads_cut_by_the_atlas_are_split(self):
        # A cube's six quads: sdf-atlas charts by normal, so every face is its own chart or
        # quads are split along a diagonal; either way each corner gets one UV.
        bpy.ops.mesh.primitive_cube_add()
        obj = bpy.context.active_object
        bpy.ops.object.modifier_add(type="SUBSURF")
        bpy.ops.object.modifier_apply(modifier="Subdivision")
        s = obj.sdf_bake
        s.size, s.uv_mode, s.density, s.points = 128, "GENERATE", "POINTS", 1000
        self.assertEqual(self.bake(), {"FINISHED"})
        ours = corner_table(obj, "SDF Atlas")
        # Every loop triangle's UVs have positive area seen from the front: not mirrored.
        uv = ours[1].reshape(-1, 3, 2)
        e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
        area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        self.assertTrue((area > 0).all(), area.min())

    def import_glb(self, path):
        names = set(bpy.data.objects.keys())
        self.assertEqual(bpy.ops.import_scene.gltf(filepath=str(path)), {"FINISHED"})
        new = [o for o in bpy.data.objects if o.name not in names and o.type == "MESH"]
        self.assertEqual(len(new), 1)
        obj = new[0]
        # The importer's material shows the baked base colour through a UV map of the mesh.
        tree = obj.material_slots[0].material.node_tree
        bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
        img_node = linked_from(bsdf.inputs["Base Color"])
        self.assertEqual(img_node.bl_idname, "ShaderNodeTexImage")
        uv_node = linked_from(img_node.inputs["Vector"])
        if uv_node is not None:
            while uv_node.bl_idname != "ShaderNodeUVMap":  # through a mapping node
                uv_node = linked_from(uv_node.inputs[0])
            uv_name = uv_node.uv_map
        else:
            uv_name = next(l.name for l in obj.data.uv_layers if l.active_render)
        self.imported_image = img_node.image
        table = corner_table(obj, uv_name)
        bpy.data.objects.remove(obj)
        return table

    def test_cycles_matches_sdf_view_and_gltf_import(self):
        folder = self.save("suzanne")
        obj = self.suzanne()
        self.assertEqual(self.bake(), {"FINISHED"})
        glb = folder / "sdf_textures" / "Suzanne.glb"
        ours = corner_table(obj, "UVMap")
        imported = self.import_glb(glb)
        # The importer reads the same texture through the same UVs.
        self.assertLess(max_uv_difference(ours, imported), 1e-5)
        self.assertEqual(image_hash(self.imported_image), image_hash(bpy.data.images["Suzanne SDF basecolor"]))
        ref = self.check_scene(glb, "suzanne")
        linear = self.render_check(obj, ref, "suzanne", "linear")
        self.assertGreaterEqual(linear["object_psnr"], MIN_OBJECT_PSNR, linear)
        # Cycles filters 8-bit sRGB textures before decoding them (sdf-view decodes first):
        # darker pattern edges, reported, not tested against the threshold.
        self.render_check(obj, ref, "suzanne", "byte")
        # The threshold tells a wrong colour space apart.
        wrong = self.render_check(obj, ref, "suzanne", "noncolor")
        self.assertLess(wrong["object_psnr"], MIN_OBJECT_PSNR - 5, wrong)
        if os.environ.get("SDF_BLENDER_SHADED"):
            self.render_shaded("suzanne")

    def render_shaded(self, name):
        """The add-on's material as it is (normal map, roughness, metallic) under a grey sky
        and a sun (azimuth 40, elevation 55 in sdf-view's convention), for looking at."""
        scene = bpy.context.scene
        scene.world.color = (0.35, 0.35, 0.35)
        if scene.world.node_tree is not None:
            bg = scene.world.node_tree.nodes["Background"]
            bg.inputs["Color"].default_value = (0.35, 0.35, 0.35, 1.0)
            bg.inputs["Strength"].default_value = 1.0
        # Closer and larger than the check, to see the relief.
        scene.camera.data.angle_y *= 0.6
        scene.render.resolution_x, scene.render.resolution_y = 480, 360
        az, el = math.radians(40), math.radians(55)
        towards = Vector((math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)))
        towards = Vector((towards.x, -towards.z, towards.y))  # glTF to Blender
        sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
        sun.data.energy = 2.0
        sun.rotation_euler = towards.to_track_quat("Z", "Y").to_euler()
        scene.collection.objects.link(sun)
        scene.cycles.max_bounces = 4
        scene.render.filepath = str(RENDERS / f"{name}_cycles_shaded.png")
        bpy.ops.render.render(write_still=True)

    def test_cycles_matches_sdf_view_on_generated_atlas(self):
        folder = self.save("sphere_render")
        obj = self.sphere()
        self.assertEqual(self.bake(), {"FINISHED"})
        ref = self.check_scene(folder / "sdf_textures" / "Sphere.glb", "sphere")
        linear = self.render_check(obj, ref, "sphere", "linear")
        self.assertGreaterEqual(linear["object_psnr"], MIN_OBJECT_PSNR, linear)
        if os.environ.get("SDF_BLENDER_SHADED"):
            self.render_shaded("sphere")

    def test_cycles_matches_sdf_view_on_the_bunny(self):
        # A scanned model: 69 451 triangles, no UVs, imported with Blender's OBJ importer.
        model = MODELS / "bunny.obj"
        if not model.is_file():
            self.skipTest(f"skipped: {model} absent")
        folder = self.save("bunny")
        bpy.ops.wm.obj_import(filepath=str(model))
        obj = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = obj
        self.assertEqual(len(obj.data.uv_layers), 0)
        s = obj.sdf_bake
        s.preset, s.size, s.density, s.points = "leopard", 512, "POINTS", 8000
        self.assertEqual(self.bake(), {"FINISHED"})
        self.assertEqual(obj.data.uv_layers.active.name, "SDF Atlas")  # auto: no UVs, an atlas
        ref = self.check_scene(folder / "sdf_textures" / "bunny.glb", "bunny", 240, 240)
        linear = self.render_check(obj, ref, "bunny", "linear")
        self.assertGreaterEqual(linear["object_psnr"], MIN_OBJECT_PSNR, linear)
        if os.environ.get("SDF_BLENDER_SHADED"):
            self.render_shaded("bunny")

    def check_scene(self, glb, name, width=240, height=180):
        """sdf-view's albedo AOV of the baked glb, framed by sdf-view; the same camera, film
        and colour management set up for Cycles. Returns the sdf-view image."""
        ref = RENDERS / f"{name}_sdf-view.png"
        text = run([
            VIEW, "render", glb, "--aov", "albedo", "--azimuth", 30, "--elevation", 20, "--fov", 35,
            "--width", width, "--height", height, "--spp", SPP, "--print-camera", "--quiet", "-o", ref,
        ])
        m = re.search(r"--look-from (\S+) --look-at (\S+) --up (\S+) --fov (\S+)", text)
        self.assertIsNotNone(m, text)
        look_from, look_at, up = (Vector([float(c) for c in m.group(i).split(",")]) for i in (1, 2, 3))
        fov = float(m.group(4))

        # glTF (x, y, z) is Blender (x, -z, y).
        def to_blender(v):
            return Vector((v.x, -v.z, v.y))

        eye, target, up = to_blender(look_from), to_blender(look_at), to_blender(up)
        forward = (target - eye).normalized()
        right = forward.cross(up).normalized()
        true_up = right.cross(forward)
        cam_data = bpy.data.cameras.new("check")
        cam_data.sensor_fit = "VERTICAL"  # sdf-view's fov is vertical, whatever the aspect
        cam_data.angle_y = math.radians(fov)
        cam_data.clip_start = 0.01
        cam = bpy.data.objects.new("check", cam_data)
        bpy.context.scene.collection.objects.link(cam)
        # Blender cameras look down -Z with +Y up.
        cam.matrix_world = Matrix.Translation(eye) @ Matrix((right, true_up, -forward)).transposed().to_4x4()

        scene = bpy.context.scene
        scene.camera = cam
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = SPP
        scene.cycles.use_adaptive_sampling = False
        scene.cycles.use_denoising = False
        scene.cycles.pixel_filter_type = "BOX"  # sdf-view averages jittered samples per pixel
        scene.cycles.filter_width = 1.0
        scene.cycles.max_bounces = 0
        scene.render.resolution_x, scene.render.resolution_y = width, height
        scene.render.resolution_percentage = 100
        scene.render.dither_intensity = 0.0
        scene.view_settings.view_transform = "Standard"  # plain sRGB encoding, as sdf-view
        scene.view_settings.look = "None"
        scene.view_settings.exposure = 0.0
        scene.view_settings.gamma = 1.0
        scene.render.image_settings.file_format = "PNG"
        scene.render.image_settings.color_mode = "RGB"
        world = bpy.data.worlds.new("black")  # the AOV's black background
        world.color = (0, 0, 0)
        if world.node_tree is not None:
            world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
        scene.world = world
        return ref

    def render_check(self, obj, ref, name, variant):
        """Renders the add-on's material with its base colour node shown as emission (the
        albedo sdf-view's AOV gives, through the add-on's image node and UV map) and
        compares with `ref`. `variant`: "byte", the add-on's image as it is; "linear", a
        float copy of its texels decoded to linear light (so both renderers filter the
        same values); "noncolor", the image read as Non-Color (a deliberate mistake)."""
        mat = obj.material_slots[0].material
        check = mat.copy()
        tree = check.node_tree
        node = tree.nodes["SDF Base Color"]
        original = node.image
        if variant == "linear":
            node.image = linear_copy(original)
        elif variant == "noncolor":
            node.image = original.copy()
            node.image.colorspace_settings.name = "Non-Color"
        emit = tree.nodes.new("ShaderNodeEmission")
        out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output)
        tree.links.new(node.outputs["Color"], emit.inputs["Color"])
        tree.links.new(emit.outputs["Emission"], out.inputs["Surface"])
        obj.material_slots[0].material = check
        cycles = RENDERS / f"{name}_cycles_{variant}.png"
        scene = bpy.context.scene
        scene.render.filepath = str(cycles)
        bpy.ops.render.render(write_still=True)
        obj.material_slots[0].material = mat
        # One difference scale for every figure: yellow is 0.25 (of full scale) or more.
        text = run([VIEW, "compare", cycles, ref, "--diff", RENDERS / f"{name}_diff_{variant}.png", "--diff-max", 0.25])
        a, b = load_png(cycles), load_png(ref)
        mask = (a.sum(axis=2) > 0) | (b.sum(axis=2) > 0)
        mse = float(((a - b)[mask] ** 2).mean())
        result = {
            "psnr": float(re.search(r"PSNR\s+(\S+)", text).group(1)),
            "ssim": float(re.search(r"SSIM\s+(\S+)", text).group(1)),
            "object_psnr": 10 * math.log10(1 / max(mse, 1e-12)),
            "object_pixels": int(mask.sum()),
            "spp": SPP,
        }
        line = (f"{name} ({variant}): Cycles vs sdf-view albedo PSNR {result['psnr']:.2f} dB, "
                f"SSIM {result['ssim']:.4f}; on the object's {result['object_pixels']} pixels "
                f"PSNR {result['object_psnr']:.2f} dB ({SPP} spp)")
        (RENDERS / f"{name}_{variant}.txt").write_text(line + "\n")
        print("\n" + line, file=sys.stderr)
        return result


def load_png(path):
    """An image's RGB as encoded (rows top to bottom), through Blender."""
    img = bpy.data.images.load(str(path), check_existing=False)
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1, :, :3]


def linear_copy(img):
    """A float image holding img's sRGB texels decoded to linear light."""
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(-1, 4)
    rgb = px[:, :3]
    px[:, :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    out = bpy.data.images.new(img.name + " linear", w, h, alpha=True, float_buffer=True)
    out.colorspace_settings.name = "Linear Rec.709"
    out.pixels.foreach_set(px.reshape(-1))
    out.pack()
    return out


if __name__ == "__main__":
    result = unittest.main(exit=False).result
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy 4.2 can crash in its own clean-up at interpreter exit, after every test has
    # passed; leave without it.
    os._exit(0 if result.wasSuccessful() else 1)
