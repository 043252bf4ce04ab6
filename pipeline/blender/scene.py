"""A Blender scene from a `Rig` (bpy; import only in a Blender process): an Armature with one bone
per joint, each mesh skinned to it by vertex groups and an Armature modifier, and an action with one
keyframe per pose.

    objects = build_scene(rig)          # a fresh, empty scene; returns the objects by role

Frames: Blender is Z up like ours, so positions go in unchanged (metres, scene unit scale 1). Bones
point from each joint to its child (`Rig.bone_tails`), so their rest orientations B_j are not the
identity; a pose's world-aligned rotation R_j becomes the bone-local rotation B_j^T R_j B_j, and the
root's translation t the bone-local location B_0^T t. Then Blender's deformation P_j B_j^-1 equals
our LBS transform (model.body.lbs), which `check.py` verifies on every export.
"""
from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Quaternion

from core import rotations as rot

from .rig_data import Rig, SkinnedMesh

ARMATURE = "armature"
#: viewport / render colours (RGBA) by mesh role: skin for the body, one cloth colour for the rest
_COLOURS = {"body": (0.80, 0.62, 0.52, 1.0), "cloth": (0.20, 0.38, 0.70, 1.0)}


def new_scene(fps: float) -> bpy.types.Scene:
    """An empty scene in metres at `fps` (integer frame rates; a fraction goes to fps_base)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    return scene


def add_armature(rig: Rig, scene: bpy.types.Scene) -> bpy.types.Object:
    """The rig's skeleton as an Armature object at the origin; bones named by joint."""
    data = bpy.data.armatures.new(f"{rig.name}_{ARMATURE}")
    obj = bpy.data.objects.new(f"{rig.name}_{ARMATURE}", data)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    tails = rig.bone_tails()
    bones = []
    for j, name in enumerate(rig.joint_names):
        bone = data.edit_bones.new(name)
        bone.head, bone.tail, bone.roll = rig.rest_joints[j].tolist(), tails[j].tolist(), 0.0
        if rig.parents[j] >= 0:
            bone.parent = bones[rig.parents[j]]
        bones.append(bone)
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def add_skinned_mesh(mesh: SkinnedMesh, armature: bpy.types.Object, joint_names, scene,
                     colour: tuple[float, ...]) -> bpy.types.Object:
    """`mesh` as a smooth-shaded object parented to `armature`, one vertex group per joint."""
    data = bpy.data.meshes.new(mesh.name)
    data.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    data.update()
    data.shade_smooth()
    data.materials.append(_material(f"{mesh.name}_material", colour))
    obj = bpy.data.objects.new(mesh.name, data)
    scene.collection.objects.link(obj)
    obj.parent = armature
    obj.modifiers.new("armature", "ARMATURE").object = armature
    groups = [obj.vertex_groups.new(name=n) for n in joint_names]
    rows, cols = np.nonzero(mesh.weights > 0.0)
    # bpy has no bulk setter for vertex-group weights: one call per (vertex, joint) influence.
    for v, j, w in zip(rows.tolist(), cols.tolist(), mesh.weights[rows, cols].tolist()):
        groups[j].add((v,), w, "REPLACE")
    return obj


def _material(name: str, colour) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = colour  # the Workbench's material colour
    return mat


def bone_local_rotations(rig: Rig, armature: bpy.types.Object) -> np.ndarray:
    """(P, J, 4) quaternions (w, x, y, z: Blender's order) of the poses in each bone's rest frame,
    sign-continuous along the action so Blender's interpolation between keys takes the short way."""
    b = np.array([np.array(armature.data.bones[n].matrix_local.to_3x3()) for n in rig.joint_names])  # (J, 3, 3)
    local = np.einsum("jba,pjbc,jcd->pjad", b, rot.rotvec_to_matrix(rig.theta), b)  # B^T R B
    q = rot.matrix_to_quat(local)[..., [3, 0, 1, 2]]
    for k in range(1, len(q)):
        flip = (q[k] * q[k - 1]).sum(-1) < 0
        q[k, flip] *= -1.0
    return q


def add_action(rig: Rig, armature: bpy.types.Object, scene: bpy.types.Scene) -> None:
    """One keyframe per pose (pose k at frame k + 1) after the rest pose at frame 0."""
    quats = bone_local_rotations(rig, armature)
    root = armature.pose.bones[rig.joint_names[0]]
    b0 = np.array(armature.data.bones[rig.joint_names[0]].matrix_local.to_3x3())
    armature.animation_data_create()
    armature.animation_data.action = bpy.data.actions.new(f"{rig.name}_poses")
    for bone in armature.pose.bones:
        bone.rotation_mode = "QUATERNION"
    for frame in range(rig.n_poses + 1):
        for j, name in enumerate(rig.joint_names):
            bone = armature.pose.bones[name]
            bone.rotation_quaternion = Quaternion(quats[frame - 1, j].tolist()) if frame else Quaternion()
            bone.keyframe_insert("rotation_quaternion", frame=frame)
        root.location = (b0.T @ rig.transl[frame - 1]).tolist() if frame else (0.0, 0.0, 0.0)
        root.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 0, rig.n_poses
    scene.frame_set(0)


def build_scene(rig: Rig) -> dict[str, bpy.types.Object]:
    """A fresh scene holding the rig: {'armature': ..., mesh name: object, ...}."""
    scene = new_scene(rig.fps)
    armature = add_armature(rig, scene)
    objects = {ARMATURE: armature}
    for m in rig.meshes:
        colour = _COLOURS["body" if m.name == "body" else "cloth"]
        objects[m.name] = add_skinned_mesh(m, armature, rig.joint_names, scene, colour)
    if rig.n_poses:
        add_action(rig, armature, scene)
    armature.matrix_world = Matrix.Identity(4)
    return objects
