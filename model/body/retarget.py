"""Retargeting BVH motion onto our pose joints, and our poses back to BVH.

Mocap clips rest in a T-pose (all channels zero), our rest is an A-pose, and their axes differ
(BVH: Y up, the actor facing +Z; ours: Z up, facing -Y). For each of our joints j mapped to a BVH
joint b (numbered steps in ``retarget_rotations``):

    D_b(t) = A G_b(t) A^T        the BVH joint's world rotation from its rest, in our axes
                                 (A = BVH_TO_WORLD; the BVH rest's world rotations are I)
    C_j    = the rest correction (``rest_corrections``): the parent's C, then for a joint with
             a segment in REST_SEGMENTS the smallest rotation that takes our rest segment
             direction (so turned) to the BVH rest one; a joint without one keeps its rest
             relative to its parent
    W_j(t) = D_b(t) C_j          our joint's world rotation from our rest
    theta_j = log(W_parent(j)^T W_j)

so at the clip's rest our limbs point where the BVH's rest limbs point (our arms go horizontal),
and each bone then turns in the world as the mocap bone does. A segment runs from a joint to the
first of its listed ends that the BVH has (a missing joint is skipped: the BVH bone spans two of
ours); where the BVH's segment has zero length (a zero OFFSET, as CMU's ``Neck`` on ``Spine1``),
its direction is the next one with length along the listed ends, which then stands for ours;
no segment at all means the parent's C (the feet keep I: see FLAT_FEET). The torso (spine, neck, clavicles, head) takes one
correction, from the pelvis -> neck axis: mocap spines are near-straight polylines whose
per-bone directions come from the skeleton fit, not from a posture, so aligning them bone by
bone would bend our spine by +-20 deg at the clip's rest; the axis keeps our spine's shape and
follows the clip's overall lean. Unmapped joints keep their rest relative to their parent;
unmapped BVH joints (LHipJoint, Neck1, ...) act through the world rotations of the mapped ones
below them; those with no mapped joint below them lose their motion: expected beyond our leaf
joints (fingers, toes), warned about (``UnmappedJointWarning``) anywhere else, as are our joints
with no source. Root motion: the BVH root's displacement from the first frame, in our
axes, scaled by our leg length over the clip's; ``ground`` then lifts or lowers it so the feet
stand on the rest body's ground plane (``ground_align``).

Name maps are data: {our joint: BVH joint}; as TOML, a [joints] table of the same pairs.
"""
from __future__ import annotations

import sys
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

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

# Per joint, the rest segment whose direction defines its correction C_j: (start joint, candidate
# ends, nearest first; see the module docstring for which is used). Joints not listed take their
# parent's C (the torso above spine1, the clavicles, the head, the hands continuing the forearms)
# but for the feet, which keep C = I: mocap rests stand flat-footed, facing forward, whatever
# their legs do (CMU's legs splay 20 deg at rest, its feet do not).
_TORSO = ("pelvis", ("neck", "head", "spine3", "spine2"))
REST_SEGMENTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "spine1": _TORSO,
    **{f"{s}_{a}": (f"{s}_{a}", tuple(f"{s}_{e}" for e in ends)) for s in _SIDES for a, ends in [
        ("shoulder", ("elbow", "wrist")), ("elbow", ("wrist",)),
        ("hip", ("knee", "ankle")), ("knee", ("ankle",))]},
}
FLAT_FEET = ("left_ankle", "right_ankle")
# A bone shorter than this fraction of the skeleton's size has no direction (CMU writes zero
# OFFSETs; a real bone is over 1 % of the body height).
_MIN_BONE = 1e-3

# Points of the mean body's left sole, relative to its left ankle joint at rest (m), picked
# greedily from the foot's convex hull so that their lowest one is within 8 mm of the lowest
# foot vertex for any heading, foot pitches of +-50 deg and rolls of +-30 deg (the first is the
# lowest vertex at rest); the right sole mirrors them (x -> -x). The toes stay at rest on the
# foot, so the sole is rigid on the ankle joint.
MEAN_SOLE_OFFSETS = np.array([
    [-0.025, -0.162, -0.071], [0.026, 0.022, -0.066], [0.002, -0.185, -0.065], [0.003, 0.051, -0.058],
    [0.019, -0.170, -0.067], [0.004, 0.045, -0.064], [0.035, -0.157, -0.066], [-0.030, -0.167, -0.070],
    [-0.020, 0.032, -0.057], [-0.032, -0.184, -0.057], [0.054, -0.094, -0.057], [-0.018, 0.028, -0.064],
])


class UnmappedJointWarning(UserWarning):
    """A BVH joint's rotation reaches none of our joints, or one of our joints has no source."""


@dataclass
class Motion:
    """A pose sequence on our joints: theta (T, J, 3) rad, transl (T, 3) m, at fps.

    transl is in our body frame (Z up, -Y forward, m): frame t's pelvis is at rest pelvis +
    transl[t] (BodyModel.forward(transl=...)). ground_z: None, or the height (m, same frame) of
    the ground plane transl was aligned to (``ground_align``): the rest body's sole height,
    about -0.819 for the mean body; add (0, 0, -ground_z) to stand the motion on z = 0.
    """

    theta: np.ndarray
    transl: np.ndarray
    fps: float
    source_fps: float
    joint_names: tuple[str, ...] = POSE_JOINTS
    ground_z: float | None = None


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


def _extent(points: np.ndarray) -> float:
    """The largest side of the bounding box of the finite rows of points (K, 3)."""
    finite = points[np.isfinite(points).all(-1)]
    return float(np.ptp(finite, axis=0).max()) if len(finite) > 1 else 0.0


def rest_corrections(our_rest: np.ndarray, their_rest: np.ndarray,
                     mapped: np.ndarray) -> np.ndarray:
    """C (J, 3, 3) per joint (see the module docstring): C_j = S_j C_parent, S_j the smallest
    rotation taking our rest segment direction, turned by C_parent, to theirs (I where the BVH
    segment is missing or has no length; C_parent = I for the root and the FLAT_FEET).

    our_rest, their_rest: (J, 3) rest joint positions in our axes (theirs only read where
    mapped (J,) bool, in any unit). Never NaN: zero-length and unmapped segments are skipped.
    Our rest segments have length (rest joints are distinct).
    """
    tol = _MIN_BONE * _extent(their_rest[mapped])
    out = np.tile(np.eye(3), (len(POSE_JOINTS), 1, 1))
    for j, name in enumerate(POSE_JOINTS):  # parents come first
        if JOINT_PARENTS[j] >= 0 and name not in FLAT_FEET:
            out[j] = out[JOINT_PARENTS[j]]
        start, ends = REST_SEGMENTS.get(name, (name, ()))
        s = POSE_JOINTS.index(start)
        present = [e for e in map(POSE_JOINTS.index, ends) if mapped[e]]
        if not mapped[s] or not present:
            continue
        # Ours: to the first end present; theirs: to the first one at a distance (past a
        # zero-length bone, the next bone's direction stands for it).
        ours = our_rest[present[0]] - our_rest[s]
        theirs = next((d for d in (their_rest[e] - their_rest[s] for e in present) if np.linalg.norm(d) > tol),
                      None)
        if theirs is not None:
            # The smallest extra swing after the parent's C: a child adds no twist about its
            # bone, so a straightened elbow turns about its hinge only.
            out[j] = rot.rotation_between(out[j] @ ours, theirs) @ out[j]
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


def posed_joints(theta: np.ndarray, rest_joints: np.ndarray,
                 transl: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics in numpy, as BodyModel.forward poses joints: (positions (N, J, 3) m,
    world rotations (N, J, 3, 3)) of poses theta (N, J, 3) on rest_joints (J, 3), plus transl
    (N, 3)."""
    world = world_from_local(theta)
    pos = np.empty(world.shape[:-1])
    for j, p in enumerate(JOINT_PARENTS):
        pos[:, j] = rest_joints[j] if p < 0 else pos[:, p] + world[:, p] @ (rest_joints[j] - rest_joints[p])
    return (pos if transl is None else pos + np.asarray(transl, float)[:, None]), world


def _leg_length(joints: np.ndarray) -> float:
    """Hip-knee-ankle length averaged over the legs present (NaN joints absent; hip-ankle where
    the knee is absent); NaN without a leg. Any unit."""
    lengths = []
    for side in _SIDES:
        hip, knee, ankle = (joints[POSE_JOINTS.index(f"{side}_{n}")] for n in ("hip", "knee", "ankle"))
        through_knee = np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
        lengths.append(through_knee if np.isfinite(knee).all() else np.linalg.norm(ankle - hip))
    lengths = np.array(lengths)
    return float(lengths[np.isfinite(lengths)].mean()) if np.isfinite(lengths).any() else float("nan")


def _root_scale(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Metres per BVH unit: our leg over theirs, else our joints' height span over theirs."""
    leg = _leg_length(theirs)
    if np.isfinite(leg) and leg > 0:
        return _leg_length(ours) / leg
    mapped = np.isfinite(theirs).all(-1)
    span = np.ptp(theirs[mapped, 2]) if mapped.sum() > 1 else 0.0
    return float(np.ptp(ours[mapped, 2]) / span) if span > 0 else 1.0


def _unmapped_message(clip: BvhClip, name_map: Mapping[str, str], present: Mapping[str, int]) -> str | None:
    """The UnmappedJointWarning text for a clip, or None when every BVH rotation reaches one of
    our joints and each of ours has a source. BVH joints below a mapped leaf of ours (fingers
    under the wrist, toes under the ankle, a jaw under the head) are expected to be dropped."""
    n = len(clip.names)
    mapped = np.zeros(n, bool)
    mapped[list(present.values())] = True
    leaves = {present[name] for name in present if POSE_JOINTS.index(name) not in JOINT_PARENTS}
    feeds = mapped.copy()  # a mapped joint lies at or below it
    for j in range(n - 1, 0, -1):  # children come after their parents
        feeds[clip.parents[j]] |= feeds[j]
    anchor = np.full(n, -1)  # the nearest mapped ancestor
    for j in range(1, n):
        p = clip.parents[j]
        anchor[j] = p if mapped[p] else anchor[p]
    beyond = np.isin(anchor, list(leaves))  # below a mapped leaf of ours
    rotates = np.array([any(c.lower().endswith("rotation") for c in ch) for ch in clip.channels])
    unmapped = rotates & ~mapped & ~beyond
    lost = [clip.names[j] for j in np.flatnonzero(unmapped & ~feeds)]
    missing = [name for name in POSE_JOINTS if name not in present]
    parts = []
    if lost:
        parts.append(f"BVH joint(s) {', '.join(lost)} rotate but are not mapped and no mapped joint "
                     f"lies below them, so their motion is dropped")
    if missing:
        why = [f"{name} ({name_map[name]!r} not in the file)" if name in name_map else f"{name} (not in name_map)"
               for name in missing]
        # Candidates: the unmapped BVH joints hanging from the BVH joint of each missing joint's
        # nearest mapped ancestor of ours (the pelvis is always mapped).
        parents = sorted({present[_mapped_ancestor(name, present)] for name in missing})
        spare = {clip.names[p]: [clip.names[k] for k in np.flatnonzero(unmapped & (anchor == p))] for p in parents}
        spare = "; ".join(f"under {p}: {', '.join(names)}" for p, names in spare.items() if names)
        parts.append(f"pose joint(s) {', '.join(why)} have no source and stay at rest relative to their "
                     f"parent ({'unmapped BVH joints ' + spare if spare else 'no unmapped BVH joint near them'})")
    where = "BVH clip" if clip.source is None else f"BVH file {clip.source}"
    return f"{where}: {'; '.join(parts)}. Pass name_map={{our joint: BVH joint}} to map them." if parts else None


def _mapped_ancestor(name: str, present: Mapping[str, int]) -> str:
    """Our nearest ancestor of joint ``name`` that has a BVH source."""
    j = JOINT_PARENTS[POSE_JOINTS.index(name)]
    while POSE_JOINTS[j] not in present:
        j = JOINT_PARENTS[j]
    return POSE_JOINTS[j]


def _caller_level() -> int:
    """warnings.warn's stacklevel for the first frame outside this module: the warning points at
    the user's call, whichever entry point (load_bvh, retarget_clip, ...) it went through."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__") == __name__:
        frame, level = frame.f_back, level + 1
    return level


def retarget_rotations(clip: BvhClip, name_map: Mapping[str, str],
                       rest_joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """theta (N, J, 3) and the clip's rest joints in our axes (J, 3) (NaN where unmapped).

    Warns (UnmappedJointWarning) about BVH rotations that reach none of our joints and about
    our joints with no source; raises ValueError without a root (pelvis) mapping.
    """
    missing = sorted(set(name_map.values()) - set(clip.names))
    present = {ours: clip.names.index(theirs) for ours, theirs in name_map.items()
               if theirs in clip.names}
    if "pelvis" not in present:
        raise ValueError(f"the BVH root joint must be mapped to 'pelvis'; BVH joints: "
                         f"{clip.names}; unmatched names in name_map: {missing}")
    message = _unmapped_message(clip, name_map, present)
    if message is not None:
        warnings.warn(message, UnmappedJointWarning, stacklevel=_caller_level())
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
    theta = local_from_world(world)
    if not np.isfinite(theta).all():  # the parser refuses non-finite channels: a bug if reached
        bad = sorted({POSE_JOINTS[j] for j in np.flatnonzero(~np.isfinite(theta).all((0, 2)))})
        raise ValueError(f"retargeting gave non-finite rotations for {bad}")
    return theta, their_rest


def retarget_clip(clip: BvhClip, fps: float | None = None,
                  name_map: Mapping[str, str] | str | Path | None = None,
                  rest_joints: np.ndarray | None = None, ground: bool | str = False) -> Motion:
    """A BVH clip as a Motion on our joints (see the module docstring; arguments as load_bvh)."""
    names = load_name_map(name_map)
    mode = _ground_mode(ground)
    ours = MEAN_REST_JOINTS if rest_joints is None else np.asarray(rest_joints, float)
    theta, their_rest = retarget_rotations(clip, names, ours)
    _, g_pos = clip.global_transforms()
    root = g_pos[:, clip.names.index(names["pelvis"])] @ BVH_TO_WORLD.T
    transl = (root - root[:1]) * _root_scale(ours, their_rest)
    motion = Motion(theta=theta, transl=transl, fps=clip.fps, source_fps=clip.fps)
    motion = motion if fps is None else resample(motion, fps)
    return motion if mode is None else ground_align(motion, ours, mode)


def _ground_mode(ground: bool | str | None) -> str | None:
    if ground is None or ground is False:
        return None
    if ground is True:
        return "frame"
    if ground in ("clip", "frame"):
        return ground
    raise ValueError(f"ground must be False, True, 'clip' or 'frame', got {ground!r}")


def sole_points(rest_joints: np.ndarray) -> np.ndarray:
    """(2, K, 3) rest sole points (m) of the left and right foot of a body with rest_joints
    (J, 3): the mean body's (MEAN_SOLE_OFFSETS) on its ankles, scaled by its leg length."""
    scale = _leg_length(rest_joints) / _leg_length(MEAN_REST_JOINTS)
    mirror = np.array([-1.0, 1.0, 1.0])
    return np.stack([rest_joints[POSE_JOINTS.index(f"{side}_ankle")] + scale * MEAN_SOLE_OFFSETS * m
                     for side, m in (("left", 1.0), ("right", mirror))])


def ground_align(motion: Motion, rest_joints: np.ndarray | None = None, mode: str = "frame") -> Motion:
    """The motion with transl[:, 2] shifted so its lowest sole point lies on the rest body's
    ground plane z = ground_z (the lowest rest sole point, our body frame, m).

    mode "clip": one shift for the whole clip, its lowest frame touching the ground (jumps and
    flight phases stay in the air); "frame": a shift per frame, the lowest foot on the ground in
    every frame (removes the vertical drift a proportion mismatch gives, and any jump).
    rest_joints (J, 3): the body the motion is for; default the mean body.
    """
    if mode not in ("clip", "frame"):
        raise ValueError(f"mode must be 'clip' or 'frame', got {mode!r}")
    rest = MEAN_REST_JOINTS if rest_joints is None else np.asarray(rest_joints, float)
    soles = sole_points(rest)  # (2, K, 3)
    ankles = [POSE_JOINTS.index(f"{side}_ankle") for side in _SIDES]
    pos, world = posed_joints(motion.theta, rest, motion.transl)
    # Each sole point rides rigidly on its ankle: p(t) = ankle(t) + W_ankle(t) (s - ankle_rest).
    rel = soles - rest[ankles][:, None]  # (2, K, 3)
    z = pos[:, ankles, 2][..., None] + np.einsum("tfc,fkc->tfk", world[:, ankles, 2], rel)  # (T, 2, K)
    lowest = z.min(axis=(1, 2))  # (T,)
    ground_z = float(soles[..., 2].min())
    shift = ground_z - (lowest if mode == "frame" else lowest.min())
    transl = motion.transl.copy()
    transl[:, 2] += shift
    return Motion(theta=motion.theta, transl=transl, fps=motion.fps, source_fps=motion.source_fps,
                  joint_names=motion.joint_names, ground_z=ground_z)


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
                  joint_names=motion.joint_names, ground_z=motion.ground_z)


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
             rest_joints: np.ndarray | None = None, ground: bool | str = False) -> Motion:
    """A BVH clip retargeted onto our pose joints.

    Args:
        path: the .bvh file (ValueError naming it and the line on malformed content).
        fps: resample to this frame rate (slerp of rotations, linear translation); None keeps
            the clip's rate.
        name_map: {our joint: BVH joint name} dict, or a TOML file path (see retarget); default
            ``CMU_NAME_MAP`` (CMU / Mixamo-style names: Hips, LeftUpLeg, ...). BVH joints whose
            rotation reaches none of ours, and our joints with no source, are warned about
            (UnmappedJointWarning).
        rest_joints: (J, 3) our rest joints to retarget onto; default the mean body's.
        ground: False keeps the root height of the clip (its first frame at our rest pelvis);
            True or "frame" shifts every frame vertically so that its lowest sole point lies on
            the rest body's ground plane (Motion.ground_z); "clip" shifts the whole clip by one
            amount, its lowest frame touching it, which keeps jumps (see ground_align).
    Returns:
        Motion with theta (T, J, 3) radians, transl (T, 3) m in our body frame, fps, and
        ground_z (the ground plane's height, or None).
    """
    return retarget_clip(read_bvh(path), fps=fps, name_map=name_map, rest_joints=rest_joints,
                         ground=ground)
