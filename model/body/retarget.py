"""Retargeting BVH motion onto our pose joints, and our poses back to BVH.

Mocap clips rest in a T-pose (all channels zero), our rest is an A-pose, and their axes differ
(BVH: Y up, the actor facing +Z; ours: Z up, facing -Y). For each of our joints j mapped to a BVH
joint b (numbered steps in ``retarget_rotations``):

    D_b(t) = A G_b(t) A^T        the BVH joint's world rotation from its rest, in our axes
                                 (A = BVH_TO_WORLD; the BVH rest's world rotations are I)
    C_j    = smallest rotation taking our rest bone direction (j -> DIRECTION_CHILD[j]) to the
             BVH rest bone direction (b -> its mapped child); I where there is no such bone
    W_j(t) = D_b(t) C_j          our joint's world rotation from our rest
    theta_j = log(W_parent(j)^T W_j)

so at the clip's rest our bones point where the BVH's rest bones point (our arms go horizontal),
and each bone then turns in the world as the mocap bone does. Unmapped joints keep their rest
relative to their parent; unmapped BVH joints (LHipJoint, Neck1, fingers...) act through the
world rotations of the mapped ones. Root motion: the BVH root's displacement from the first
frame, in our axes, scaled by our leg length over the clip's.

Name maps are data: {our joint: BVH joint}; as TOML, a [joints] table of the same pairs.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from core import rotations as rot
from model.body.bvh import BvhClip, read_bvh
from model.body.spaces import JOINT_PARENTS, MEAN_REST_JOINTS, POSE_JOINTS

# BVH (Y up, facing +Z, +X the actor's left) -> ours (Z up, facing -Y, +X the body's left).
BVH_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

_SIDES = {"left": "Left", "right": "Right"}
# CMU (cgspeed/Bandai conversions) and Mixamo-style names; spine1..3 differ between the two.
CMU_NAME_MAP: dict[str, str] = {
    "pelvis": "Hips", "spine1": "LowerBack", "spine2": "Spine", "spine3": "Spine1",
    "neck": "Neck", "head": "Head",
    **{f"{s}_{ours}": f"{S}{theirs}" for s, S in _SIDES.items() for ours, theirs in [
        ("clavicle", "Shoulder"), ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"),
        ("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot")]},
}
MIXAMO_NAME_MAP: dict[str, str] = {
    **CMU_NAME_MAP, "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2",
}

# The child whose direction defines each joint's bone, for the rest-pose correction C_j.
DIRECTION_CHILD: dict[str, str] = {
    "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head",
    **{f"{s}_{a}": f"{s}_{b}" for s in _SIDES for a, b in [
        ("clavicle", "shoulder"), ("shoulder", "elbow"), ("elbow", "wrist"),
        ("hip", "knee"), ("knee", "ankle")]},
}


@dataclass
class Motion:
    """A pose sequence on our joints: theta (T, J, 3) rad, transl (T, 3) m, at fps."""

    theta: np.ndarray
    transl: np.ndarray
    fps: float
    source_fps: float
    joint_names: tuple[str, ...] = POSE_JOINTS


def load_name_map(source: Mapping[str, str] | str | Path | None) -> dict[str, str]:
    """A validated {our joint: BVH name} map from a dict, a TOML file ([joints] table or flat
    pairs), or None (CMU_NAME_MAP)."""
    if source is None:
        return dict(CMU_NAME_MAP)
    if isinstance(source, (str, Path)):
        data = tomllib.loads(Path(source).read_text())
        source = data.get("joints", data)
    unknown = sorted(set(source) - set(POSE_JOINTS))
    if unknown:
        raise ValueError(f"name_map has unknown joint(s) {unknown}; keys must be our pose joints "
                         f"({', '.join(POSE_JOINTS)}), values BVH joint names")
    return {str(k): str(v) for k, v in source.items()}


def rest_corrections(our_rest: np.ndarray, their_rest: np.ndarray,
                     mapped: np.ndarray) -> np.ndarray:
    """C (J, 3, 3): per joint, the smallest rotation from our rest bone direction to theirs.

    our_rest, their_rest: (J, 3) rest joint positions in our axes (theirs only read where
    mapped (J,) bool); joints without a mapped direction child get I.
    """
    out = np.tile(np.eye(3), (len(POSE_JOINTS), 1, 1))
    for name, child in DIRECTION_CHILD.items():
        j, c = POSE_JOINTS.index(name), POSE_JOINTS.index(child)
        if mapped[j] and mapped[c]:
            out[j] = rot.rotation_between(our_rest[c] - our_rest[j], their_rest[c] - their_rest[j])
    return out


def local_from_world(world: np.ndarray) -> np.ndarray:
    """theta (N, J, 3) from world rotations W (N, J, 3, 3): theta_j = log(W_p^T W_j)."""
    local = world.copy()
    for j, p in enumerate(JOINT_PARENTS):
        if p >= 0:
            local[:, j] = np.swapaxes(world[:, p], -1, -2) @ world[:, j]
    return rot.matrix_to_rotvec(local)


def world_from_local(theta: np.ndarray) -> np.ndarray:
    """World rotations (N, J, 3, 3) of poses theta (N, J, 3): W_j = W_p R_j."""
    r = rot.rotvec_to_matrix(theta)
    world = r.copy()
    for j, p in enumerate(JOINT_PARENTS):
        if p >= 0:
            world[:, j] = world[:, p] @ r[:, j]
    return world


def _leg_length(joints: np.ndarray) -> float:
    hip, knee, ankle = (joints[POSE_JOINTS.index(f"left_{n}")] for n in ("hip", "knee", "ankle"))
    return float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))


def retarget_rotations(clip: BvhClip, name_map: Mapping[str, str],
                       rest_joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """theta (N, J, 3) and the clip's rest joints in our axes (J, 3) (NaN where unmapped)."""
    missing = sorted(set(name_map.values()) - set(clip.names))
    present = {ours: clip.names.index(theirs) for ours, theirs in name_map.items()
               if theirs in clip.names}
    if "pelvis" not in present:
        raise ValueError(f"the BVH root joint must be mapped to 'pelvis'; BVH joints: "
                         f"{clip.names}; unmatched names in name_map: {missing}")
    # 1. World rotations and rest positions of the mapped BVH joints, in our axes.
    g_rot, _ = clip.global_transforms()
    a = BVH_TO_WORLD
    mapped = np.array([name in present for name in POSE_JOINTS])
    idx = np.array([present.get(name, 0) for name in POSE_JOINTS])
    their_rest = np.where(mapped[:, None], clip.rest_positions()[idx] @ a.T, np.nan)
    d = a @ g_rot[:, idx] @ a.T  # (N, J, 3, 3)
    # 2. Rest-pose corrections, then our world rotations W_j = D_b C_j; unmapped joints follow
    #    their parent.
    c = rest_corrections(rest_joints, their_rest, mapped)
    world = d @ c
    for j, p in enumerate(JOINT_PARENTS):
        if not mapped[j]:
            world[:, j] = world[:, p]
    # 3. Back to local rotations.
    return local_from_world(world), their_rest


def retarget_clip(clip: BvhClip, fps: float | None = None,
                  name_map: Mapping[str, str] | str | Path | None = None,
                  rest_joints: np.ndarray | None = None) -> Motion:
    """A BVH clip as a Motion on our joints (see the module docstring)."""
    names = load_name_map(name_map)
    ours = MEAN_REST_JOINTS if rest_joints is None else np.asarray(rest_joints, float)
    theta, their_rest = retarget_rotations(clip, names, ours)
    _, g_pos = clip.global_transforms()
    root = g_pos[:, clip.names.index(names["pelvis"])] @ BVH_TO_WORLD.T
    theirs_leg = _leg_length(their_rest)
    scale = _leg_length(ours) / theirs_leg if np.isfinite(theirs_leg) and theirs_leg > 0 else 1.0
    transl = (root - root[:1]) * scale
    motion = Motion(theta=theta, transl=transl, fps=clip.fps, source_fps=clip.fps)
    return motion if fps is None else resample(motion, fps)


def resample(motion: Motion, fps: float) -> Motion:
    """The motion at a new frame rate over the same duration: slerp between the two nearest
    source frames per joint, linear interpolation of the translation."""
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a positive number, got {fps}")
    n = len(motion.theta)
    duration = (n - 1) / motion.fps
    times = np.arange(int(np.floor(duration * fps + 1e-6)) + 1) / fps
    pos = np.clip(times * motion.fps, 0, n - 1)
    i0 = np.minimum(np.floor(pos).astype(int), max(n - 2, 0))
    i1 = np.minimum(i0 + 1, n - 1)
    t = pos - i0
    q = rot.rotvec_to_quat(motion.theta)
    theta = rot.quat_to_rotvec(rot.slerp(q[i0], q[i1], np.broadcast_to(t[:, None], q[i0].shape[:2])))
    transl = motion.transl[i0] * (1 - t[:, None]) + motion.transl[i1] * t[:, None]
    return Motion(theta=theta, transl=transl, fps=float(fps), source_fps=motion.source_fps,
                  joint_names=motion.joint_names)


def pose_to_clip(theta: np.ndarray, fps: float, bvh_rest: np.ndarray | None = None,
                 our_rest: np.ndarray | None = None, transl: np.ndarray | None = None,
                 name_map: Mapping[str, str] | None = None, units_per_metre: float = 100.0,
                 order: str = "ZXY") -> BvhClip:
    """The inverse of retarget_clip: poses (N, J, 3) on our joints as a BVH clip whose skeleton is
    our joint tree resting at ``bvh_rest`` (J, 3) (our axes, m; default ``our_rest``, e.g. our
    joints in a T-pose to write a T-pose-rest clip). transl (N, 3) m moves the root.
    Names from name_map (default CMU); BVH axes (Y up), units_per_metre (100 = cm)."""
    names = load_name_map(name_map)
    theta = np.asarray(theta, float)
    ours = MEAN_REST_JOINTS if our_rest is None else np.asarray(our_rest, float)
    rest = ours if bvh_rest is None else np.asarray(bvh_rest, float)
    a = BVH_TO_WORLD
    # 1. Our world rotations, the rest corrections, and the BVH joints' world rotations
    #    G = A^T (W C^T) A, then their local rotations along our tree.
    c = rest_corrections(ours, rest, np.ones(len(POSE_JOINTS), bool))
    g = a.T @ (world_from_local(theta) @ np.swapaxes(c, -1, -2)) @ a
    local = g.copy()
    for j, p in enumerate(JOINT_PARENTS):
        if p >= 0:
            local[:, j] = np.swapaxes(g[:, p], -1, -2) @ g[:, j]
    # 2. Skeleton: offsets in BVH axes and units; End Sites continue each leaf's bone by half.
    pos = rest @ a * units_per_metre  # rows: A^T p
    offsets = np.array([pos[j] - (pos[p] if p >= 0 else pos[j]) for j, p in enumerate(JOINT_PARENTS)])
    leaves = [j for j in range(len(POSE_JOINTS)) if j not in JOINT_PARENTS]
    end_sites = {j: 0.5 * offsets[j] for j in leaves}
    # 3. Channels: the root position (BVH units) then Euler angles in degrees.
    leg = _leg_length(ours) / _leg_length(pos @ a.T)  # metres per BVH unit of the reader
    shift = np.zeros((len(theta), 3)) if transl is None else np.asarray(transl, float)
    root = pos[0] + (shift @ a) / leg
    angles = np.degrees(rot.matrix_to_euler(local, order))  # (N, J, 3)
    rot_channels = [f"{axis}rotation" for axis in order]
    channels = [["Xposition", "Yposition", "Zposition"] + rot_channels] + [
        list(rot_channels) for _ in POSE_JOINTS[1:]]
    motion = np.concatenate([root, angles.reshape(len(theta), -1)], axis=1)
    return BvhClip(names=[names.get(n, n) for n in POSE_JOINTS], parents=list(JOINT_PARENTS),
                   offsets=offsets, channels=channels, end_sites=end_sites, motion=motion,
                   frame_time=1.0 / fps)


def load_bvh(path: str | Path, fps: float | None = None,
             name_map: Mapping[str, str] | str | Path | None = None,
             rest_joints: np.ndarray | None = None):
    """A BVH clip retargeted onto our pose joints.

    Args:
        path: the .bvh file.
        fps: resample to this frame rate (slerp of rotations, linear translation); None keeps
            the clip's rate.
        name_map: {our joint: BVH joint name} dict, or a TOML file path (see retarget); default
            ``CMU_NAME_MAP`` (CMU / Mixamo-style names: Hips, LeftUpLeg, ...).
        rest_joints: (J, 3) our rest joints to retarget onto; default the mean body's.
    Returns:
        Motion with theta (T, J, 3) radians, transl (T, 3) m, fps.
    """
    return retarget_clip(read_bvh(path), fps=fps, name_map=name_map, rest_joints=rest_joints)
