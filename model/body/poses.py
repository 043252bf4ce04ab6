"""Pose sources: named poses (data) and seeded random poses within the joint limits.

A pose is theta (J, 3): axis-angle in radians per joint of ``spaces.POSE_JOINTS``, relative to
the parent, in world-aligned axes of the rest pose (see ``limits`` for the signs). The canonical
pose is Anny's rest A-pose (all zeros). BVH clips: see ``model.body.bvh``.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from model.body import limits
from model.body.spaces import POSE_JOINTS, _check_rng, joint_index

Vec = tuple[float, float, float]


def _mirror(v: Vec) -> Vec:
    """A left joint's axis-angle mirrored onto the right joint (x = 0 plane)."""
    return (v[0], -v[1], -v[2])


def _symmetric(**left: Vec) -> dict[str, Vec]:
    out = dict(left)
    for name, v in left.items():
        if name.startswith("left_"):
            out[name.replace("left_", "right_")] = _mirror(v)
    return out


# Degrees. The T-pose values undo the mean body's rest arm: the upper arm hangs 48.3 deg below
# horizontal, the elbow is flexed 43 deg with the forearm forward, the hand bends 6 deg; they were
# measured on the mean body, so other shapes reach horizontal arms within a few degrees.
_STRAIGHT_ELBOW: Vec = (32.2, 2.8, 28.6)
NAMED_POSES_DEG: dict[str, dict[str, Vec]] = {
    "canonical": {},
    "a_pose": {},
    "t_pose": _symmetric(left_shoulder=(0.0, -48.3, 1.0), left_elbow=_STRAIGHT_ELBOW,
                         left_wrist=(2.5, -2.2, 5.6)),
    "arms_up": _symmetric(left_shoulder=(-2.0, -118.3, 0.7), left_elbow=_STRAIGHT_ELBOW,
                          left_wrist=(2.5, -2.2, 5.6)),
    "sit": _symmetric(spine1=(5.0, 0.0, 0.0), left_hip=(-90.0, 0.0, 0.0),
                      left_knee=(90.0, 0.0, 0.0)),
    "walk": {
        "pelvis": (0.0, 0.0, -4.0), "spine2": (2.0, 0.0, 6.0),
        "left_hip": (-25.0, 0.0, 0.0), "right_hip": (15.0, 0.0, 0.0),
        "left_knee": (8.0, 0.0, 0.0), "right_knee": (40.0, 0.0, 0.0),
        "left_ankle": (-8.0, 0.0, 0.0), "right_ankle": (10.0, 0.0, 0.0),
        "left_shoulder": (20.0, 0.0, 0.0), "right_shoulder": (-20.0, 0.0, 0.0),
        # 15 deg more elbow flexion about each hinge axis (limits._LEFT_ELBOW_AXES, mirrored)
        "left_elbow": (-11.2, -1.0, -9.9), "right_elbow": (-11.2, 1.0, 9.9),
    },
}
POSE_NAMES: tuple[str, ...] = tuple(NAMED_POSES_DEG)


def pose_from_dict(joints: Mapping[str, Sequence[float]], degrees: bool = True) -> np.ndarray:
    """theta (J, 3) float64 (radians) from {joint: axis-angle}; other joints at rest."""
    theta = np.zeros((len(POSE_JOINTS), 3))
    for name, value in joints.items():
        vec = np.asarray(value, dtype=float)
        if vec.shape != (3,) or not np.isfinite(vec).all():
            raise ValueError(f"pose value for {name!r} must be 3 finite numbers, got {value!r}")
        theta[joint_index(name)] = np.radians(vec) if degrees else vec
    return theta


def named_pose(name: str) -> np.ndarray:
    """A named pose as theta (J, 3) float64 radians; names in ``POSE_NAMES``."""
    if name not in NAMED_POSES_DEG:
        raise ValueError(f"unknown pose name {name!r}; known poses: {', '.join(POSE_NAMES)}")
    return pose_from_dict(NAMED_POSES_DEG[name])


def random_pose(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    """n random poses (n, J, 3) float64 radians, uniform in each joint's sampling box
    (limits.SAMPLE_LO/SAMPLE_HI, inside the range of motion) shrunk towards the rest pose by
    ``scale`` in [0, 1] (1 = the full box)."""
    _check_rng(rng)
    if not 0.0 <= scale <= 1.0:
        raise ValueError(f"scale must lie in [0, 1], got {scale}")
    if int(n) < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    u = rng.uniform(limits.SAMPLE_LO * scale, limits.SAMPLE_HI * scale,
                    size=(int(n), len(POSE_JOINTS), 3))
    return limits.from_limit_frame(u)
