"""The baked maps into the object's materials: image nodes wired into the Principled BSDF.

Nodes the add-on owns are found by name (`SDF ...`), so a second bake updates them and
their images in place instead of adding more."""

import os

import bpy

from .runner import BakeError

# map -> (node name, image suffix, colour space)
IMAGE_NODES = {
    "basecolor": ("SDF Base Color", "basecolor", "sRGB"),
    "normal": ("SDF Normal", "normal", "Non-Color"),
    "metallicRoughness": ("SDF Metallic Roughness", "metallicRoughness", "Non-Color"),
    "height": ("SDF Height", "height", "Non-Color"),
    "id": ("SDF ID", "id", "Non-Color"),
}
UV_NODE = "SDF UV"
NORMAL_MAP_NODE = "SDF Normal Map"
SEPARATE_NODE = "SDF Separate Metallic Roughness"
OWNED = {n for n, _, _ in IMAGE_NODES.values()} | {UV_NODE, NORMAL_MAP_NODE, SEPARATE_NODE}


def image_name(obj, key):
    return f"{obj.name} SDF {IMAGE_NODES[key][1]}"


def _principled(tree):
    """The Principled BSDF feeding the output's surface, else any, else a new one."""
    out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output), None)
    if out is None:
        out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"), None)
    if out is not None and out.inputs["Surface"].is_linked:
        node = out.inputs["Surface"].links[0].from_node
        if node.bl_idname == "ShaderNodeBsdfPrincipled":
            return node
    node = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)
    if node is None:
        node = tree.nodes.new("ShaderNodeBsdfPrincipled")
        node.location = (0, 300)
    if out is None:
        out = tree.nodes.new("ShaderNodeOutputMaterial")
        out.location = (node.location.x + 400, node.location.y)
    if not out.inputs["Surface"].is_linked:
        tree.links.new(node.outputs["BSDF"], out.inputs["Surface"])
    return node


def _node(tree, name, kind, location):
    node = tree.nodes.get(name)
    if node is not None and node.bl_idname != kind:
        tree.nodes.remove(node)
        node = None
    if node is None:
        node = tree.nodes.new(kind)
        node.name = node.label = name
    node.location = location
    return node


def _link(tree, out_socket, in_socket):
    for link in list(in_socket.links):
        tree.links.remove(link)
    tree.links.new(out_socket, in_socket)


def load_image(obj, key, path, pack, existing=None):
    """The image for map `key`: the one already used (updated in place), else a new one.
    `pack`: keep the pixels in the .blend (the file at `path` is temporary)."""
    name = image_name(obj, key)
    img = existing or bpy.data.images.get(name)
    if img is None:
        img = bpy.data.images.load(path, check_existing=False)
        img.name = name
    else:
        if img.packed_file:
            img.unpack(method="REMOVE")
        img.source = "FILE"
        img.filepath = path
        img.reload()
    if not pack and bpy.data.filepath:
        try:
            img.filepath = bpy.path.relpath(path)
        except ValueError:  # another drive on Windows
            img.filepath = path
    img.colorspace_settings.name = IMAGE_NODES[key][2]
    if img.size[0] == 0:
        raise BakeError(f"could not load {os.path.basename(path)}")
    if pack:
        img.pack()
        # Unpacking then writes beside the .blend, not to the bake's temporary folder.
        img.filepath_raw = f"//{os.path.basename(path)}"
    return img


def update(material, obj, images, uv_name, factors):
    """Wires `images` (map key -> path) into `material`. `factors`: glTF material factors
    (roughness, metallic) used where a map is absent."""
    tree = material.node_tree
    bsdf = _principled(tree)
    x, y = bsdf.location.x, bsdf.location.y
    wanted = set(images)
    # Maps of an earlier bake that this one did not make.
    for key, (name, _, _) in IMAGE_NODES.items():
        if key not in wanted and name in tree.nodes:
            tree.nodes.remove(tree.nodes[name])
    if "normal" not in wanted and NORMAL_MAP_NODE in tree.nodes:
        tree.nodes.remove(tree.nodes[NORMAL_MAP_NODE])
    if "metallicRoughness" not in wanted and SEPARATE_NODE in tree.nodes:
        tree.nodes.remove(tree.nodes[SEPARATE_NODE])

    uv = _node(tree, UV_NODE, "ShaderNodeUVMap", (x - 1100, y - 200))
    uv.uv_map = uv_name
    rows = {"basecolor": 0, "metallicRoughness": -300, "normal": -600, "height": -900, "id": -1200}
    for key, path in images.items():
        name = IMAGE_NODES[key][0]
        node = _node(tree, name, "ShaderNodeTexImage", (x - 750, y + rows[key]))
        node.image = load_image(obj, key, path["file"], path["pack"], node.image)
        node.interpolation = "Linear"
        node.extension = "EXTEND"  # the bake dilates charts: no wrap across the border
        _link(tree, uv.outputs["UV"], node.inputs["Vector"])

    bsdf_in = bsdf.inputs
    _link(tree, tree.nodes[IMAGE_NODES["basecolor"][0]].outputs["Color"], bsdf_in["Base Color"])
    if "normal" in wanted:
        nmap = _node(tree, NORMAL_MAP_NODE, "ShaderNodeNormalMap", (x - 300, y - 600))
        nmap.space = "TANGENT"
        nmap.uv_map = uv_name
        _link(tree, tree.nodes[IMAGE_NODES["normal"][0]].outputs["Color"], nmap.inputs["Color"])
        _link(tree, nmap.outputs["Normal"], bsdf_in["Normal"])
    elif bsdf_in["Normal"].is_linked and bsdf_in["Normal"].links[0].from_node.name in OWNED:
        tree.links.remove(bsdf_in["Normal"].links[0])
    if "metallicRoughness" in wanted:
        sep = _node(tree, SEPARATE_NODE, "ShaderNodeSeparateColor", (x - 300, y - 300))
        sep.mode = "RGB"
        _link(tree, tree.nodes[IMAGE_NODES["metallicRoughness"][0]].outputs["Color"], sep.inputs["Color"])
        # glTF packing: G roughness, B metallic.
        _link(tree, sep.outputs["Green"], bsdf_in["Roughness"])
        _link(tree, sep.outputs["Blue"], bsdf_in["Metallic"])
    else:
        for socket, value in (("Roughness", factors[0]), ("Metallic", factors[1])):
            if bsdf_in[socket].is_linked and bsdf_in[socket].links[0].from_node.name in OWNED:
                tree.links.remove(bsdf_in[socket].links[0])
            if value is not None:
                bsdf_in[socket].default_value = value


def materials_for(obj):
    """The object's materials (one slot each, deduplicated), a new one if it has none."""
    mats = []
    for slot in obj.material_slots:
        if slot.material is not None and slot.material not in mats:
            mats.append(slot.material)
    if not mats:
        mat = bpy.data.materials.get(f"{obj.name} SDF") or bpy.data.materials.new(f"{obj.name} SDF")
        if not obj.material_slots:
            obj.data.materials.append(mat)
        else:
            obj.material_slots[0].material = mat
        mats.append(mat)
    for mat in mats:
        if mat.node_tree is None:
            mat.use_nodes = True  # Blender 4.x; 5.x materials always have a tree
    return mats
