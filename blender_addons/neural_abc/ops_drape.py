"""Drape: the project's physics drape of the garment on the body (`nabc blender dress`), in the
background with progress; the draped garment comes back skinned to the body's armature."""
from __future__ import annotations

import os

import bpy

from . import scene_io
from .command import NabcCommand, body_json_for, job_folder, target_armature
from .runner import NabcError


def _poses(text: str) -> list[str]:
    return [p.strip() for p in text.replace(";", ",").split(",") if p.strip()]


def _assign_action(arm, action) -> bool:
    """Give `arm` the drape's action when it has none (Blender >= 4.4 also needs an action slot)."""
    if action is None or (arm.animation_data is not None and arm.animation_data.action is not None):
        return False
    data = arm.animation_data_create()
    data.action = action
    if hasattr(data, "action_slot") and data.action_slot is None:
        slots = list(getattr(data, "action_suitable_slots", ()))
        if slots:
            data.action_slot = slots[0]
    return True


class NABC_OT_drape(NabcCommand, bpy.types.Operator):
    bl_idname = "neural_abc.drape"
    bl_label = "Drape"
    bl_description = ("Simulate the garment on the body with the project's drape pipeline (minutes on a CPU; "
                      "Esc cancels); the garment comes back skinned to the body's armature")

    _arm_name: str = ""

    def prepare(self, context):
        props = context.scene.neural_abc
        arm = target_armature(context)
        garment_json = bpy.path.abspath(props.garment.garment_json) if props.garment.garment_json else ""
        if not garment_json:
            raise NabcError("no garment: make one in the Garment section first")
        if not os.path.isfile(garment_json):
            raise NabcError(f"the garment file {garment_json} is gone: make the garment again")
        self._arm_name = arm.name
        work = job_folder(context, "drape")
        args = ["blender", "dress", work, "--body", body_json_for(arm, work),
                "--garment", os.path.abspath(garment_json), "--edge-length", f"{props.drape.edge_length:.6g}"]
        for pose in _poses(props.drape.poses):
            args += ["--pose", pose]
        return args, work

    def explain(self, work, failure):
        result = os.path.join(work, "result.json")
        if os.path.isfile(result):
            try:
                reason = scene_io.read_json(result, "drape result").get("reason")
            except NabcError:
                reason = None
            if reason and reason not in failure:
                return f"{failure} ({reason})"
        return failure

    def finish(self, context, work, job):
        arm = bpy.data.objects.get(self._arm_name)
        if arm is None or arm.type != "ARMATURE":
            raise NabcError(f"the body '{self._arm_name}' was removed during the drape")
        result = scene_io.read_json(os.path.join(work, "result.json"), "drape result")
        if not result.get("ok", False):
            raise NabcError(f"the drape failed: {result.get('reason', 'no reason given')}")
        tmp = scene_io.new_collection(context, "NABC drape import")
        materials, objects = set(bpy.data.materials), []
        try:
            objects = scene_io.import_glb(context, os.path.join(work, "dressed.glb"), tmp)
            garment, keep = self._take_garment(context, objects, arm)
        except BaseException:
            scene_io.remove_objects(objects)  # nothing half-imported
            raise
        finally:
            bpy.data.collections.remove(tmp)
            for mat in set(bpy.data.materials) - materials:  # the deleted duplicates' materials
                if mat.users == 0:
                    bpy.data.materials.remove(mat)
        garment["nabc_garment"] = context.scene.neural_abc.garment.garment_name
        scene_io.select_only(context, [garment], active=garment)
        posed = " with the drape's poses as its action" if keep else ""
        return f"Garment '{garment.name}' draped and skinned to '{arm.name}'{posed}"

    @staticmethod
    def _take_garment(context, objects, arm):
        """Keep the imported garment, skinned to `arm`; delete the drape's own body and armature."""
        garments = [o for o in objects if o.type == "MESH" and o.name.startswith("garment")]
        if not garments:
            raise NabcError("the drape's dressed.glb holds no garment mesh")
        garment = garments[0]
        scene_io.garment_bone_check(garment, arm)
        imported_arm = next((o for o in objects if o.type == "ARMATURE"), None)
        action = imported_arm.animation_data.action if imported_arm and imported_arm.animation_data else None
        scene_io.reparent_skinned(garment, arm, imported_arm)
        keep = context.scene.neural_abc.drape.keep_poses and _assign_action(arm, action)
        if keep:  # rest at the first frame, a pose per frame after it
            context.scene.frame_start, context.scene.frame_end = (round(f) for f in action.frame_range)
        scene_io.remove_objects([o for o in objects if o is not garment])
        if action is not None and not keep and action.users == 0:
            bpy.data.actions.remove(action)
        return garment, keep


classes = (NABC_OT_drape,)
