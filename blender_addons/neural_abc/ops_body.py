"""Body: a rigged body from the phenotype sliders and identity (`nabc blender body`)."""
from __future__ import annotations

import json
import os

import bpy

from . import scene_io
from .command import NabcCommand, QuickOperator, job_folder, target_armature
from .props import PHENOTYPES
from .runner import NabcError


class NABC_OT_body_create(NabcCommand, bpy.types.Operator):
    bl_idname = "neural_abc.body_create"
    bl_label = "Create Body"
    bl_description = "A rigged body (armature `body_armature`, skinned mesh `body`) from the sliders and identity"

    def prepare(self, context):
        p = context.scene.neural_abc.body
        work = job_folder(context, "body")
        args = ["blender", "body", work]
        for name in PHENOTYPES:
            args += [f"--{name}", f"{getattr(p, name):.6g}"]
        if p.identity.strip():
            args += ["--identity", p.identity.strip()]
        return args, work

    def finish(self, context, work, job):
        coll = scene_io.new_collection(context, "NABC Body")
        objects = scene_io.import_glb(context, os.path.join(work, "body.glb"), coll)
        arm = next((o for o in objects if o.type == "ARMATURE"), None)
        mesh = next((o for o in objects if o.type == "MESH"), None)
        if arm is None or mesh is None:
            scene_io.remove_objects(objects)
            bpy.data.collections.remove(coll)
            raise NabcError(f"{work}/body.glb holds no armature with a mesh")
        params_path = os.path.join(work, "body.json")
        with open(params_path, encoding="utf-8") as fh:
            arm["nabc_body"] = fh.read()  # the parameters travel with the .blend, not with the work folder
        arm["nabc_body_json"] = params_path
        context.scene.neural_abc.body_object = arm
        scene_io.select_only(context, [arm, mesh], active=arm)
        return f"Body '{arm.name}' created: {len(arm.data.bones)} bones, {len(mesh.data.vertices)} vertices"


class NABC_OT_body_read(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.body_read"
    bl_label = "Sliders from Body"
    bl_description = "Set the sliders and identity to the selected body's parameters"
    bl_options = frozenset({"REGISTER", "UNDO"})

    def act(self, context) -> str:
        arm = target_armature(context)
        try:
            params = json.loads(arm["nabc_body"])
        except (KeyError, json.JSONDecodeError) as exc:
            raise NabcError(f"'{arm.name}' carries no readable body parameters ({exc})") from None
        p = context.scene.neural_abc.body
        for name in PHENOTYPES:
            setattr(p, name, float(params.get("shape", {}).get(name, 0.5)))
        p.identity = ",".join(f"{k}={v:g}" for k, v in sorted(params.get("identity", {}).items()))
        return f"Sliders set from '{arm.name}'"


classes = (NABC_OT_body_create, NABC_OT_body_read)
