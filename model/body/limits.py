"""Per-joint limits of the pose space, for sampling (data table).

A limit is a box ``lo <= u <= hi`` (degrees) on the joint's axis-angle written in a limit frame:
``u = A @ theta_j``, with ``A`` (3, 3) orthonormal rows. The frame is the world-aligned rest frame
(A = I: x = the body's left, y = backward, z = up) unless a joint gives its own axes (the elbow
hinge). Signs for the world frame, worked out once for the rest A-pose:

- spine/neck/head x > 0 bends forward; y > 0 bends to the body's right; z > 0 turns to the left.
- hip and shoulder x < 0 swing the limb forward, x > 0 backward; left hip/shoulder y < 0 abducts
  (raises sideways); knee x > 0 flexes; ankle x < 0 dorsiflexes (toes up).
- clavicle y < 0 elevates (left), z < 0 protracts (left).
- the elbow frame: u_x = flexion about the hinge (the rest elbow is already flexed 43 deg, so
  -40 is straight), u_y = twist about the forearm, u_z = the small remaining axis.

Only left and central joints are tabled; a right joint mirrors its left one through the x = 0
plane, which maps an axis-angle (x, y, z) to (x, -y, -z): the same box in a frame with
rows (a_x, -a_y, -a_z).

Box bounds on the axis-angle components are a sampling prior, not anatomy: they keep random poses
plausible and non-self-penetrating for most bodies, they are not enforced on given poses.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.body.spaces import POSE_JOINTS


@dataclass(frozen=True)
class JointLimit:
    """Box limits of one joint.

    lo, hi: degrees, per limit-frame axis. axes: None for the world-aligned frame, or two 3-vectors
    (first axis, second axis) in world coordinates, orthonormalised with the third = cross.
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


# The elbow hinge of the mean body's left arm: flexion axis = upper arm x forearm, measured at rest.
_LEFT_ELBOW_AXES = ((-0.746, -0.066, -0.663), (0.511, -0.694, -0.507))

_LEFT_AND_CENTRAL: dict[str, JointLimit] = {
    "pelvis":        JointLimit((-15, -10, -40), (15, 10, 40)),
    "spine1":        JointLimit((-10, -10, -12), (25, 10, 12)),
    "spine2":        JointLimit((-10, -10, -12), (20, 10, 12)),
    "spine3":        JointLimit((-10, -8, -10), (15, 8, 10)),
    "neck":          JointLimit((-20, -20, -35), (30, 20, 35)),
    "head":          JointLimit((-25, -15, -35), (25, 15, 35)),
    "left_clavicle": JointLimit((-10, -20, -20), (10, 5, 15)),
    "left_shoulder": JointLimit((-110, -110, -60), (45, 35, 60)),
    "left_elbow":    JointLimit((-40, -50, -5), (100, 50, 5), _LEFT_ELBOW_AXES),
    "left_wrist":    JointLimit((-40, -25, -25), (40, 25, 25)),
    "left_hip":      JointLimit((-100, -40, -35), (25, 15, 35)),
    "left_knee":     JointLimit((0, -3, -8), (130, 3, 8)),
    "left_ankle":    JointLimit((-20, -15, -20), (40, 15, 20)),
}

_MIRROR = np.diag([1.0, -1.0, -1.0])


def _frame(limit: JointLimit) -> np.ndarray:
    if limit.axes is None:
        return np.eye(3)
    a = np.asarray(limit.axes[0], float)
    a /= np.linalg.norm(a)
    b = np.asarray(limit.axes[1], float)
    b = b - (b @ a) * a  # Gram-Schmidt: the tabled axes are measured, not exactly orthogonal
    b /= np.linalg.norm(b)
    return np.stack([a, b, np.cross(a, b)])


def _build() -> tuple[dict[str, JointLimit], np.ndarray, np.ndarray, np.ndarray]:
    limits, frames = {}, []
    for name in POSE_JOINTS:
        left = name.replace("right_", "left_")
        limit = _LEFT_AND_CENTRAL[left]
        frame = _frame(limit)
        if name.startswith("right_"):
            frame = frame @ _MIRROR  # rows (a_x, -a_y, -a_z)
        limits[name] = limit
        frames.append(frame)
    lo = np.radians([limits[n].lo for n in POSE_JOINTS])
    hi = np.radians([limits[n].hi for n in POSE_JOINTS])
    return limits, np.stack(frames), lo, hi


JOINT_LIMITS, LIMIT_FRAMES, LIMIT_LO, LIMIT_HI = _build()
"""JOINT_LIMITS: name -> JointLimit (a right joint shows its left joint's entry, mirrored in
LIMIT_FRAMES). LIMIT_FRAMES (J, 3, 3); LIMIT_LO, LIMIT_HI (J, 3) radians, in POSE_JOINTS order."""


def to_limit_frame(theta: np.ndarray) -> np.ndarray:
    """u = A_j theta_j for poses (..., J, 3) -> (..., J, 3), radians."""
    return np.einsum("jab,...jb->...ja", LIMIT_FRAMES, theta)


def from_limit_frame(u: np.ndarray) -> np.ndarray:
    """theta_j = A_j^T u_j, the inverse of to_limit_frame (the frames are orthonormal)."""
    return np.einsum("jba,...jb->...ja", LIMIT_FRAMES, u)


def within_limits(theta: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """(..., J) bool: whether each joint's rotation lies inside its box (radians tolerance)."""
    u = to_limit_frame(np.asarray(theta, float))
    return ((u >= LIMIT_LO - tol) & (u <= LIMIT_HI + tol)).all(-1)
