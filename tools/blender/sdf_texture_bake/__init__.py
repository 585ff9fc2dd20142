"""SDF Texture Bake: bakes the sdf-textures patterns onto the active object with the
`sdf-bake` binary and wires the maps into its material. See README.md beside this file."""

import json
import os
import shutil
import tempfile
import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from . import glb, material, mesh_io, runner
from .runner import BakeError


def _prefs(context):
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon else None


def binary(context):
    prefs = _prefs(context)
    return runner.find_binary(prefs.binary if prefs else "")


class SDF_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    binary: StringProperty(
        name="sdf-bake binary",
        description="Path to sdf-bake; empty: the one on PATH",
        subtype="FILE_PATH",
    )

    def draw(self, context):
        self.layout.prop(self, "binary")
        try:
            path = binary(context)
            self.layout.label(text=f"Using {path}", icon="CHECKMARK")
        except BakeError as e:
            self.layout.label(text=str(e), icon="ERROR")


def _search_presets(self, context, edit_text):
    try:
        names = [name for name, _ in runner.list_presets(binary(context))]
    except Exception:  # a search field must not raise
        return []
    text = edit_text.lower()
    return [n for n in names if text in n.lower()] or names


class SDF_BakeSettings(bpy.types.PropertyGroup):
    preset_source: EnumProperty(
        name="Preset from",
        items=[
            ("BUILTIN", "Built-in", "A preset built into sdf-bake"),
            ("FILE", "File", "A preset .toml file"),
        ],
        default="BUILTIN",
    )
    preset: StringProperty(
        name="Preset", default="giraffe", search=_search_presets,
        description="Built-in preset (the list comes from sdf-bake --list-presets)",
    )
    preset_file: StringProperty(name="Preset file", subtype="FILE_PATH", description="A preset .toml file")
    seed: IntProperty(name="Seed", default=1, min=0, description="Random seed: same seed, same pattern")
    size: IntProperty(name="Size", default=1024, min=16, max=16384, soft_max=8192, description="Texture width and height in pixels")
    density: EnumProperty(
        name="Density",
        items=[
            ("PRESET", "Preset", "The preset's point spacing"),
            ("POINTS", "Points", "Number of points on the surface"),
            ("SPACING", "Spacing", "Point spacing, in units of the square root of the surface area"),
        ],
        default="PRESET",
    )
    points: IntProperty(name="Points", default=20000, min=3, description="Number of points on the surface")
    spacing: FloatProperty(name="Spacing", default=0.02, min=1e-4, max=1.0, precision=4, description="Point spacing in units of sqrt(surface area)")
    uv_mode: EnumProperty(
        name="UVs",
        items=[
            ("AUTO", "Auto", "Keep the active UV map when it can hold a unique texture, else generate an atlas"),
            ("KEEP", "Keep Active", "Bake through the active UV map"),
            ("GENERATE", "Generate Atlas", "Generate a new atlas into its own UV map"),
        ],
        default="AUTO",
    )
    atlas_name: StringProperty(name="Atlas UV Map", default="SDF Atlas", description="UV map a generated atlas goes into")
    samples: IntProperty(name="Samples", default=1, min=1, max=64, description="Samples per texel (antialiased edges)")
    map_normal: BoolProperty(name="Normal", default=True)
    map_roughness: BoolProperty(name="Roughness", default=True)
    map_metallic: BoolProperty(name="Metallic", default=True)
    map_height: BoolProperty(name="Height", default=False)
    map_id: BoolProperty(name="ID", default=False)
    output_dir: StringProperty(
        name="Output", default="//sdf_textures/", subtype="DIR_PATH",
        description="Folder for the baked images and model; relative to the .blend "
        "(an unsaved file packs the images instead)",
    )
    pack: BoolProperty(name="Pack Images", default=False, description="Keep the images inside the .blend")

    def maps(self):
        out = ["basecolor"]
        for key in ("normal", "roughness", "metallic", "height", "id"):
            if getattr(self, f"map_{key}"):
                out.append(key)
        return out


def _clean(name):
    return bpy.path.clean_name(name) or "object"


def _write_atomic(path, data):
    tmp = f"{path}.part"
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


class SDF_OT_bake(bpy.types.Operator):
    """Bake the SDF pattern onto the active object and wire the maps into its material"""

    bl_idname = "object.sdf_texture_bake"
    bl_label = "Bake SDF Texture"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            cls.poll_message_set("Select a mesh object")
            return False
        if obj.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        return True

    # --- shared by execute (scripts, tests) and invoke/modal (the UI) ---

    def _start(self, context):
        self._t0 = time.monotonic()  # the report's time covers export and read-back too
        obj = context.active_object
        s = obj.sdf_bake
        exe = binary(context)
        if s.preset_source == "FILE":
            preset = bpy.path.abspath(s.preset_file)
            if not s.preset_file or not os.path.isfile(preset):
                raise BakeError(f"preset file not found: {preset or '(none set)'}")
        else:
            preset = s.preset.strip()
            names = [n for n, _ in runner.list_presets(exe)]
            if preset not in names:
                raise BakeError(f"unknown preset '{preset}' (built-in: {', '.join(names)})")
        has_uv = obj.data.uv_layers.active is not None
        if s.uv_mode == "KEEP" and not has_uv:
            raise BakeError(f"{obj.name} has no UV map to keep: add one or generate an atlas")
        if s.uv_mode != "KEEP" and not s.atlas_name.strip():
            raise BakeError("the atlas UV map needs a name")
        settings = {
            "preset": preset,
            "seed": s.seed,
            "size": s.size,
            "samples": s.samples,
            "uv": {"AUTO": "auto", "KEEP": "keep", "GENERATE": "generate"}[s.uv_mode],
            "maps": s.maps(),
            "points": s.points if s.density == "POINTS" else None,
            "spacing": s.spacing if s.density == "SPACING" else None,
        }
        # The bake sees the viewport's evaluation; a render at another level draws another
        # surface (the pattern slides by a fraction of a texel or more).
        self._warnings = [
            f"{m.name}: viewport level {m.levels}, render level {m.render_levels}; the bake follows the viewport"
            for m in obj.modifiers
            if m.type in {"SUBSURF", "MULTIRES"} and m.show_viewport and getattr(m, "levels", 0) != m.render_levels
        ]
        self._tmp = tempfile.mkdtemp(prefix="sdf-bake-")
        self._obj_name = obj.name
        # What the bake was started with, whatever the panel shows when it ends.
        self._settings = settings
        self._output_dir, self._pack, self._atlas_name = s.output_dir, s.pack, s.atlas_name.strip()
        model = os.path.join(self._tmp, "mesh.obj")
        depsgraph = context.evaluated_depsgraph_get()
        self._exported = mesh_io.write_obj(obj, depsgraph, model, use_uv=has_uv and s.uv_mode != "GENERATE")
        if s.uv_mode == "GENERATE" or not has_uv:
            # An atlas is certain: refuse now rather than after the bake.
            mesh_io.check_topology(obj, self._exported)
        self._output = os.path.join(self._tmp, f"{_clean(obj.name)}.glb")
        cmd = runner.command(exe, model, self._output, settings)
        expected = runner.expected_seconds(settings, len(self._exported.tri_loops))
        self._job = runner.Job(cmd, self._tmp, expected)

    def _finish(self, context):
        obj = bpy.data.objects.get(self._obj_name)
        if obj is None:
            raise BakeError("the object was removed during the bake")
        if obj.mode != "OBJECT":
            # Edit Mode keeps its own copy of the mesh, which would overwrite the atlas.
            raise BakeError(f"{obj.name} left Object Mode during the bake: bake again from Object Mode")
        out, err = self._job.result()
        try:
            summary = json.loads(out.strip().splitlines()[-1])
        except (ValueError, IndexError):
            raise BakeError("could not read sdf-bake's --json summary") from None
        baked = glb.Glb(self._output)
        mat = baked.material()
        pbr = mat.get("pbrMetallicRoughness", {})
        textures = {"basecolor": pbr.get("baseColorTexture")}
        if mat.get("normalTexture"):
            textures["normal"] = mat["normalTexture"]
        if pbr.get("metallicRoughnessTexture"):
            textures["metallicRoughness"] = pbr["metallicRoughnessTexture"]
        if textures["basecolor"] is None:
            raise BakeError("the baked model has no base colour texture")
        texcoord = textures["basecolor"].get("texCoord", 0)

        # The summary says whether sdf-bake generated an atlas (asked to, or in auto mode
        # because the UV map could not hold a unique texture).
        generated = summary.get("atlas") is not None
        if generated:
            positions, uvs = baked.triangles(texcoord)
            corner_uv = mesh_io.corner_uvs(self._exported, positions, uvs)
        # Where files go is decided before touching the scene: every check comes first, so
        # a failed bake leaves the file as it was. A relative folder needs a saved .blend;
        # without one the images are packed and the baked model is not kept.
        relative = self._output_dir.startswith("//") or not self._output_dir
        folder = None if relative and not bpy.data.filepath else bpy.path.abspath(self._output_dir or "//")
        pack = self._pack or folder is None
        if folder is not None:
            try:
                os.makedirs(folder, exist_ok=True)
            except OSError as e:
                raise BakeError(f"cannot create the output folder {folder}: {e.strerror}") from None
        image_dir = self._tmp if pack else folder
        stem = _clean(obj.name)
        images = {}
        try:
            for key, tex in textures.items():
                data, _ = baked.image_bytes(tex["index"])
                path = os.path.join(image_dir, f"{stem}_{key}.png")
                _write_atomic(path, data)
                images[key] = {"file": path, "pack": pack}
            for key in ("height", "id"):
                if key in self._settings["maps"]:
                    src = os.path.join(self._tmp, f"{stem}_{key}.png")
                    dst = os.path.join(image_dir, f"{stem}_{key}.png")
                    if src != dst:
                        shutil.copyfile(src, dst + ".part")
                        os.replace(dst + ".part", dst)
                    images[key] = {"file": dst, "pack": pack}
            if folder is not None:
                # The baked model and texture state, for other tools (engines, sdf-view).
                for ext in (".glb", ".sdfstate"):
                    src = os.path.splitext(self._output)[0] + ext
                    if os.path.isfile(src):
                        dst = os.path.join(folder, stem + ext)
                        shutil.copyfile(src, dst + ".part")
                        os.replace(dst + ".part", dst)
        except OSError as e:
            raise BakeError(f"cannot write to {folder}: {e.strerror}") from None

        split = 0
        if generated:
            uv_name = self._atlas_name
            split = mesh_io.apply_atlas(obj, self._exported, corner_uv, uv_name)
        else:
            uv_name = self._exported.uv_name
        factors = (pbr.get("roughnessFactor", 1.0), pbr.get("metallicFactor", 1.0))
        for mat_ in material.materials_for(obj):
            material.update(mat_, obj, images, uv_name, factors)
            others = [o.name for o in bpy.data.objects if o != obj and any(sl.material == mat_ for sl in o.material_slots)]
            if others:
                self._warnings.append(
                    f"material {mat_.name} is shared with {len(others)} other object(s) ({others[0]}...): they show this bake too"
                )
        obj.data.update()

        secs = time.monotonic() - self._t0
        msg = (
            f"Baked {os.path.basename(self._settings['preset'])} onto {obj.name} ({self._settings['size']}² in {secs:.1f} s, "
            f"sdf-bake {summary.get('seconds', 0.0):.1f} s, UV map '{uv_name}'"
        )
        if generated:
            msg += ", new atlas"
        if split:
            msg += f", {split} faces split along atlas seams"
        msg += ", images packed)" if pack else f", images in {image_dir})"
        self.report({"INFO"}, msg)
        for line in self._warnings + [l.strip() for l in err.splitlines() if "warning" in l.lower()]:
            self.report({"WARNING"}, line)

    def _cleanup(self, context):
        job = getattr(self, "_job", None)
        if job is not None:
            job.cancel()
        tmp = getattr(self, "_tmp", None)
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
            self._tmp = None
        context.window_manager.progress_end()

    def _fail(self, context, e):
        self._cleanup(context)
        text = str(e).strip().splitlines()[0] if str(e).strip() else ""
        if not isinstance(e, BakeError):
            # Not a foreseen failure: still one line, naming what went wrong.
            text = f"SDF bake failed: {type(e).__name__}" + (f": {text}" if text else "")
        self.report({"ERROR"}, text)
        return {"CANCELLED"}

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            self._start(context)
            while self._job.poll() is None:
                time.sleep(0.05)
                wm.progress_update(int(100 * self._job.fraction()))
            self._finish(context)
        except Exception as e:  # reported in one line, never a traceback
            return self._fail(context, e)
        self._cleanup(context)
        return {"FINISHED"}

    def invoke(self, context, event):
        if context.window is None:
            # No window (background Blender, some scripts): no events to run a modal loop on.
            return self.execute(context)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            self._start(context)
        except Exception as e:  # reported in one line, never a traceback
            return self._fail(context, e)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        wm = context.window_manager
        if event.type == "ESC":
            wm.event_timer_remove(self._timer)
            self._cleanup(context)
            self.report({"WARNING"}, "SDF bake cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._job.poll() is None:
            wm.progress_update(int(100 * self._job.fraction()))
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        try:
            self._finish(context)
        except Exception as e:  # reported in one line, never a traceback
            return self._fail(context, e)
        self._cleanup(context)
        return {"FINISHED"}


class SDF_PT_bake(bpy.types.Panel):
    bl_label = "SDF Texture Bake"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        s = context.active_object.sdf_bake
        try:
            binary(context)
        except BakeError as e:
            layout.label(text=str(e), icon="ERROR")
        layout.prop(s, "preset_source", expand=True)
        layout.prop(s, "preset" if s.preset_source == "BUILTIN" else "preset_file")
        layout.prop(s, "seed")
        layout.prop(s, "size")
        layout.prop(s, "density")
        if s.density != "PRESET":
            layout.prop(s, "points" if s.density == "POINTS" else "spacing")
        layout.prop(s, "uv_mode")
        if s.uv_mode != "KEEP":
            layout.prop(s, "atlas_name")
        layout.prop(s, "samples")
        col = layout.column(heading="Maps")
        col.label(text="Base Color (always)")
        for key in ("normal", "roughness", "metallic", "height", "id"):
            col.prop(s, f"map_{key}")
        layout.prop(s, "output_dir")
        layout.prop(s, "pack")
        layout.operator(SDF_OT_bake.bl_idname, icon="TEXTURE")


classes = (SDF_AddonPreferences, SDF_BakeSettings, SDF_OT_bake, SDF_PT_bake)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.sdf_bake = PointerProperty(type=SDF_BakeSettings)


def unregister():
    del bpy.types.Object.sdf_bake
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
