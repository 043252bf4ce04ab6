"""Bringing the nabc commands' files into the scene (bpy + mathutils only): glTF and PLY imports into
a collection, pose.json as keyframes, the pattern picture as an image."""
from __future__ import annotations

import contextlib
import json
import os

import bpy
from mathutils import Matrix, Vector

from .runner import NabcError

#: the collection where Blender's glTF importer puts bone-shape helper objects
_GLTF_HELPERS = "glTF_not_exported"


def supported(op, **kwargs) -> dict:
    """The keyword arguments `op` knows in this Blender version (importers gain options over time)."""
    names = set(op.get_rna_type().properties.keys())
    return {k: v for k, v in kwargs.items() if k in names}


def new_collection(context, name: str) -> bpy.types.Collection:
    coll = bpy.data.collections.new(name)
    context.scene.collection.children.link(coll)
    return coll


def _layer_collection(layer, coll):
    if layer.collection == coll:
        return layer
    for child in layer.children:
        found = _layer_collection(child, coll)
        if found is not None:
            return found
    return None


@contextlib.contextmanager
def _new_objects_into(context, coll):
    """Imports inside the block land in `coll`; yields the list of new objects (filled on exit)."""
    view_layer = context.view_layer
    previous = view_layer.active_layer_collection
    target = _layer_collection(view_layer.layer_collection, coll)
    if target is not None:
        view_layer.active_layer_collection = target
    before = set(bpy.data.objects)
    new: list = []
    try:
        yield new
    finally:
        view_layer.active_layer_collection = previous
        new.extend(o for o in bpy.data.objects if o not in before)


def _move_into(objects, coll) -> None:
    for obj in objects:
        for c in list(obj.users_collection):
            if c != coll:
                c.objects.unlink(obj)
        if coll not in obj.users_collection:
            coll.objects.link(obj)


def import_glb(context, path: str, coll) -> list:
    """The objects of a .glb imported into `coll` (no bone-shape helpers, no importer collections)."""
    if not os.path.isfile(path):
        raise NabcError(f"nabc wrote no {os.path.basename(path)} in {os.path.dirname(path)}")
    op = bpy.ops.import_scene.gltf
    kwargs = supported(op, disable_bone_shape=True, bone_heuristic="BLENDER", guess_original_bind_pose=True,
                       import_scene_extras=False, import_select_created_objects=False)
    collections_before = set(bpy.data.collections)
    with _new_objects_into(context, coll) as new:
        try:
            op(filepath=path, **kwargs)
        except RuntimeError as exc:
            raise NabcError(f"Blender cannot import {path}: {exc}") from None
    helpers = [o for o in new if any(c.name.startswith(_GLTF_HELPERS) for c in o.users_collection)]
    remove_objects(helpers)
    objects = [o for o in new if o not in helpers]
    # importers differ in where they link objects (the active collection, the scene's, their own)
    _move_into(objects, coll)
    for c in set(bpy.data.collections) - collections_before - {coll}:
        if not c.all_objects:
            bpy.data.collections.remove(c)
    return objects


def import_ply(context, path: str, coll):
    """One .ply mesh (our frame: Z up, metres) imported into `coll`."""
    with _new_objects_into(context, coll) as new:
        try:
            bpy.ops.wm.ply_import(filepath=path, **supported(bpy.ops.wm.ply_import, forward_axis="Y", up_axis="Z",
                                                              global_scale=1.0))
        except RuntimeError as exc:
            raise NabcError(f"Blender cannot import {path}: {exc}") from None
    if len(new) != 1:
        raise NabcError(f"{path}: expected one mesh, Blender imported {len(new)} objects")
    _move_into(new, coll)
    return new[0]


def remove_objects(objects) -> None:
    """Delete objects and the data blocks (meshes, armatures) nobody else uses (gone ones are skipped)."""
    for obj in list(objects):
        try:
            data = obj.data
        except ReferenceError:  # already removed
            continue
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and data.users == 0:
            if isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)
            elif isinstance(data, bpy.types.Armature):
                bpy.data.armatures.remove(data)


def select_only(context, objects, active=None) -> None:
    for obj in context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    if active is not None:
        context.view_layer.objects.active = active


def load_image(path: str, name: str) -> bpy.types.Image:
    """The PNG at `path` as image `name` (replacing an older one), packed into the .blend."""
    if not os.path.isfile(path):
        raise NabcError(f"nabc wrote no picture {path}")
    old = bpy.data.images.get(name)
    if old is not None:
        bpy.data.images.remove(old)
    image = bpy.data.images.load(path, check_existing=False)
    image.name = name
    image.pack()
    if not bpy.app.background:
        image.preview_ensure()
    return image


def read_json(path: str, what: str):
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except OSError as exc:
        raise NabcError(f"cannot read the {what} {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise NabcError(f"the {what} {path} is not JSON: {exc}") from None


def _rotation(axis_angle) -> Matrix:
    v = Vector(axis_angle)
    angle = v.length
    return Matrix.Rotation(angle, 3, v / angle) if angle > 1e-12 else Matrix.Identity(3)


def apply_pose(arm, pose: dict, start_frame: int, action_name: str | None = None) -> int:
    """Keyframes of pose.json's frames on `arm` from `start_frame` on; returns the number of frames.

    pose.json's rotations are per joint relative to its parent in world-aligned axes of the rest pose
    (the project's LBS convention), so with bone rest orientations B_j (`matrix_local`) the bone-local
    rotation is B_j^T R_j B_j and the root's bone-local location B_0^T t. With `action_name` the
    keys go into a new action (the armature's previous one stays in the file)."""
    names = list(pose.get("joint_names", ()))
    frames = pose.get("frames", ())
    missing = [n for n in names if n not in arm.pose.bones]
    if not names or not frames:
        raise NabcError("pose.json has no joints or no frames")
    if missing:
        raise NabcError(f"armature '{arm.name}' lacks the bones {missing[:6]}{'...' if len(missing) > 6 else ''}: "
                        "poses need the joint names of a Neural-ABC body")
    rest = {n: arm.data.bones[n].matrix_local.to_3x3() for n in names}
    if action_name:
        arm.animation_data_create()
        arm.animation_data.action = bpy.data.actions.new(action_name)
    bones = [arm.pose.bones[n] for n in names]
    for bone in bones:
        bone.rotation_mode = "QUATERNION"
    previous = {}
    for k, frame in enumerate(frames):
        theta = frame["theta"]
        if len(theta) != len(names):
            raise NabcError(f"pose.json frame {k}: {len(theta)} rotations for {len(names)} joints")
        for name, bone, axis_angle in zip(names, bones, theta):
            b = rest[name]
            q = (b.transposed() @ _rotation(axis_angle) @ b).to_quaternion()
            if name in previous:  # the short way between keys
                q.make_compatible(previous[name])
            previous[name] = q
            bone.rotation_quaternion = q
            bone.keyframe_insert("rotation_quaternion", frame=start_frame + k, group=name)
        bones[0].location = rest[names[0]].transposed() @ Vector(frame.get("transl", (0.0, 0.0, 0.0)))
        bones[0].keyframe_insert("location", frame=start_frame + k, group=names[0])
    return len(frames)


def garment_bone_check(garment, arm) -> None:
    """NabcError unless every vertex group of `garment` names a bone of `arm`."""
    unknown = [g.name for g in garment.vertex_groups if g.name not in arm.data.bones]
    if unknown:
        raise NabcError(f"the drape's garment is skinned to bones {unknown[:6]} that '{arm.name}' lacks: "
                        "drape a body made by this add-on")


def reparent_skinned(obj, arm, source_arm=None) -> None:
    """`obj` (a skinned mesh, at rest) parented to and deformed by `arm`, placed relative to it as it
    was relative to `source_arm` (the armature it came with), so it follows a body that was moved."""
    local = obj.matrix_world.copy()
    if source_arm is not None:
        local = source_arm.matrix_world.inverted() @ local
    obj.parent = arm
    obj.parent_type = "OBJECT"
    obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.matrix_basis = local
    mods = [m for m in obj.modifiers if m.type == "ARMATURE"]
    mod = mods[0] if mods else obj.modifiers.new("Armature", "ARMATURE")
    for extra in mods[1:]:
        obj.modifiers.remove(extra)
    mod.object = arm
    mod.use_vertex_groups, mod.use_bone_envelopes = True, False
    for coll in list(obj.users_collection):
        coll.objects.unlink(obj)
    for coll in arm.users_collection:
        coll.objects.link(obj)
