"""Export: the dressed, rigged body (its armature and every mesh under it) as .glb or .fbx, with the
project's export settings (pipeline/blender/export.py): all skin influences, the action sampled per
frame; glTF Y up, FBX Z up in metres."""
import os

import bpy
from bpy.props import EnumProperty, StringProperty

from . import preferences, scene_io
from .command import target_armature, tell
from .runner import NabcError

_EXTENSIONS = {"GLB": ".glb", "FBX": ".fbx"}


def _export_glb(path: str) -> None:
    op = bpy.ops.export_scene.gltf
    op(filepath=path, **scene_io.supported(
        op, export_format="GLB", use_selection=True, export_yup=True, export_skins=True, export_all_influences=True,
        export_animations=True, export_animation_mode="ACTIONS", export_force_sampling=True,
        export_frame_range=True, export_anim_slide_to_zero=False, export_optimize_animation_size=False,
        export_def_bones=False, export_apply=False, export_materials="EXPORT", export_extras=False,
        export_cameras=False, export_lights=False))


def _export_fbx(path: str) -> None:
    op = bpy.ops.export_scene.fbx
    op(filepath=path, **scene_io.supported(
        op, use_selection=True, object_types={"ARMATURE", "MESH"}, apply_unit_scale=True, global_scale=1.0,
        axis_up="Z", axis_forward="-Y", add_leaf_bones=False, use_armature_deform_only=True, bake_anim=True,
        bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False, bake_anim_simplify_factor=0.0,
        path_mode="AUTO"))


class NABC_OT_export(bpy.types.Operator):
    bl_idname = "neural_abc.export"
    bl_label = "Export"
    bl_description = "Write the body's armature and its meshes (body, garments) as .glb or .fbx"
    bl_options = frozenset({"REGISTER"})

    filepath: StringProperty(name="File", subtype="FILE_PATH", default="", options={"SKIP_SAVE"},
                             description="Output file (default: the Export section's)")
    format: EnumProperty(name="Format", items=[("SCENE", "As in the panel", ""), ("GLB", "glTF (.glb)", ""),
                                               ("FBX", "FBX (.fbx)", "")], default="SCENE", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def _target(self, context) -> tuple[str, str]:
        settings = context.scene.neural_abc.export
        fmt = settings.format if self.format == "SCENE" else self.format
        path = self.filepath or settings.filepath
        if not path:
            raise NabcError("choose an output file")
        if path.startswith("//") and not bpy.data.filepath:  # relative to a .blend not saved yet
            path = os.path.join(preferences.work_root(context), "export", path[2:])
        path = os.path.abspath(bpy.path.abspath(path))
        if not path.lower().endswith(_EXTENSIONS[fmt]):
            path = os.path.splitext(path)[0] + _EXTENSIONS[fmt]
        return fmt, path

    def execute(self, context):
        try:
            fmt, path = self._target(context)
            arm = target_armature(context, need_body=False)
            objects = [arm] + [o for o in arm.children_recursive if o.type == "MESH"]
            os.makedirs(os.path.dirname(path), exist_ok=True)
            selected = [o for o in context.view_layer.objects if o.select_get()]
            active = context.view_layer.objects.active
            scene_io.select_only(context, objects, active=arm)
            try:
                (_export_glb if fmt == "GLB" else _export_fbx)(path)
            except RuntimeError as exc:
                raise NabcError(f"Blender could not write {path}: {exc}") from None
            finally:
                scene_io.select_only(context, selected, active=active)
        except (NabcError, OSError) as exc:
            tell(self, context, "ERROR", f"Export: {exc}")
            return {"CANCELLED"}
        message = f"Exported '{arm.name}' and {len(objects) - 1} meshes to {path}"
        tell(self, context, "INFO", message)
        return {"FINISHED"}


classes = (NABC_OT_export,)
