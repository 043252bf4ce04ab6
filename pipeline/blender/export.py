"""Writing a built scene (bpy; import only in a Blender process): `.blend`, `.glb`, `.fbx` and a
rendered picture.

glTF is Y up (+Y up, +Z forward): Blender's exporter converts (`export_yup`); our reader converts
back with core.gltf. Every influence is written (JOINTS_1/WEIGHTS_1 past four), because the body's
weights have up to eight joints per vertex and dropping any moves vertices by centimetres.
FBX keeps Blender's Z-up axes and metres (`apply_unit_scale`, `axis_up='Z'`, `axis_forward='-Y'`),
deform bones only, no leaf bones: what game engines and DCC tools import as a skin.
"""
from __future__ import annotations

from pathlib import Path

import bpy

FORMATS = ("glb", "fbx", "blend")


def write_glb(path: Path) -> Path:
    """The scene as binary glTF 2.0: meshes, skin, the action as one animation (sampled per frame)."""
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_yup=True, export_skins=True,
                              export_all_influences=True, export_animations=True, export_animation_mode="ACTIONS",
                              export_force_sampling=True, export_frame_range=True, export_anim_slide_to_zero=False,
                              export_optimize_animation_size=False, export_def_bones=False, export_apply=False,
                              export_materials="EXPORT", export_extras=False, export_cameras=False,
                              export_lights=False)
    return path


def write_fbx(path: Path) -> Path:
    """The scene as FBX (binary 7.4): armature, skinned meshes, the action baked per frame."""
    bpy.ops.export_scene.fbx(filepath=str(path), object_types={"ARMATURE", "MESH"}, apply_unit_scale=True,
                             global_scale=1.0, axis_up="Z", axis_forward="-Y", add_leaf_bones=False,
                             use_armature_deform_only=True, bake_anim=True, bake_anim_use_all_actions=False,
                             bake_anim_use_nla_strips=False, bake_anim_simplify_factor=0.0, path_mode="AUTO")
    return path


def write_blend(path: Path) -> Path:
    """The scene as a .blend (relative paths, compressed), openable in Blender 5.0 and newer."""
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True, relative_remap=True, copy=True)
    return path


WRITERS = {"glb": write_glb, "fbx": write_fbx, "blend": write_blend}


def render_views(path: Path, frame: int, size: int = 384) -> Path:
    """A PNG of the scene at `frame`: front | side, orthographic, Workbench (CPU-side, headless;
    about 1 s a view here), framed on every mesh's bounding box at that frame."""
    import numpy as np
    from PIL import Image

    scene = bpy.context.scene
    scene.frame_set(frame)
    lo, hi = _bounds(scene)
    centre, extent = (lo + hi) / 2, float((hi - lo).max()) * 1.08
    _setup_workbench(scene, size)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type, cam.data.ortho_scale = "ORTHO", extent
    views = []
    for name, direction, euler in (("front", (0, -1, 0), (np.pi / 2, 0, 0)), ("side", (1, 0, 0), (np.pi / 2, 0, np.pi / 2))):
        cam.location = (centre + 3.0 * extent * np.array(direction)).tolist()
        cam.rotation_euler = euler
        scene.render.filepath = str(path.with_name(f"{path.stem}_{name}.png"))
        bpy.ops.render.render(write_still=True)
        views.append(Image.open(scene.render.filepath).convert("RGB"))
        Path(scene.render.filepath).unlink()
    bpy.data.objects.remove(cam)
    sheet = Image.new("RGB", (size * len(views), size), "white")
    for k, v in enumerate(views):
        sheet.paste(v, (k * size, 0))
    sheet.save(path)
    return path


def _bounds(scene):
    import numpy as np

    depsgraph = bpy.context.evaluated_depsgraph_get()
    pts = []
    for obj in scene.objects:
        if obj.type == "MESH":
            ev = obj.evaluated_get(depsgraph)
            mesh = ev.to_mesh()
            co = np.empty(len(mesh.vertices) * 3)
            mesh.vertices.foreach_get("co", co)
            pts.append(co.reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3])
            ev.to_mesh_clear()
    pts = np.concatenate(pts)
    return pts.min(0), pts.max(0)


def _setup_workbench(scene, size: int) -> None:
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.image_settings.file_format = "PNG"
    shading = scene.display.shading
    shading.light, shading.color_type = "STUDIO", "MATERIAL"
    shading.background_type = "VIEWPORT"
    shading.background_color = (1.0, 1.0, 1.0)
    scene.display.render_aa = "8"
    if scene.world is None:
        scene.world = bpy.data.worlds.new("world")
    scene.world.color = (1.0, 1.0, 1.0)
