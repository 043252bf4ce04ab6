"""Pose: a named pose or a retargeted BVH clip (`nabc blender pose`) keyed on the body's armature."""
from __future__ import annotations

import os

import bpy

from . import scene_io
from .command import NabcCommand, QuickOperator, job_folder, parse_json_output, run_quick, target_armature
from .runner import NabcError


class NABC_OT_poses_load(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.poses_load"
    bl_label = "Load Poses"
    bl_description = "Ask nabc for its named poses"

    def act(self, context) -> str:
        names = parse_json_output(run_quick(context, ["blender", "poses"], "Load poses"), "the named poses")
        if not isinstance(names, list):
            raise NabcError("nabc blender poses printed no list")
        p = context.scene.neural_abc.pose
        p.poses.clear()
        for name in names:
            p.poses.add().name = str(name)
        return f"{len(names)} named poses"


class NABC_OT_pose_apply(NabcCommand, bpy.types.Operator):
    bl_idname = "neural_abc.pose_apply"
    bl_label = "Apply Pose"
    bl_description = ("Key a named pose at the current frame, or a BVH clip (retargeted to the body) as a new "
                      "action from the current frame on")

    _arm_name: str = ""

    def prepare(self, context):
        p = context.scene.neural_abc.pose
        self._arm_name = target_armature(context, need_body=False).name
        work = job_folder(context, "pose")
        if p.source == "BVH":
            path = os.path.abspath(bpy.path.abspath(p.bvh_file)) if p.bvh_file else ""
            if not path or not os.path.isfile(path):
                raise NabcError(f"BVH file not found: '{path}'" if path else "choose a BVH file")
            args = ["--bvh", path]
            if p.fps > 0:
                args += ["--fps", f"{p.fps:.6g}"]
            if p.ground:
                args.append("--ground")
        else:
            if not p.pose_name.strip():
                raise NabcError("choose a named pose")
            args = ["--pose", p.pose_name.strip()]
        return ["blender", "pose", work, *args], work

    def finish(self, context, work, job):
        arm = bpy.data.objects.get(self._arm_name)
        if arm is None:
            raise NabcError(f"the armature '{self._arm_name}' was removed")
        pose = scene_io.read_json(os.path.join(work, "pose.json"), "pose file")
        p, scene = context.scene.neural_abc.pose, context.scene
        start = scene.frame_current
        if p.source == "NAMED":
            scene_io.apply_pose(arm, pose, start)
            return f"Pose '{p.pose_name}' keyed on '{arm.name}' at frame {start}"
        name = os.path.splitext(os.path.basename(p.bvh_file))[0] or "bvh"
        n = scene_io.apply_pose(arm, pose, start, action_name=name)
        fps = float(pose.get("fps", 0) or 0)
        if p.set_scene_range and fps > 0:
            scene.render.fps = max(1, round(fps))
            scene.render.fps_base = scene.render.fps / fps
            scene.frame_start, scene.frame_end = start, start + n - 1
        return f"BVH '{name}': {n} frames keyed on '{arm.name}' from frame {start}"


classes = (NABC_OT_poses_load, NABC_OT_pose_apply)
