"""Per-joint limits of the pose space: the range of motion of a human, and a narrower box to
sample random poses from (data tables).

A limit is a box ``lo <= u <= hi`` (degrees) on the joint's axis-angle written in a limit frame:
``u = A @ theta_j``, with ``A`` (3, 3) orthonormal rows. The frame is the world-aligned rest frame
(A = I: x = the body's left, y = backward, z = up) unless a joint gives its own axes (the elbow
hinge). Signs for the world frame, worked out once for the rest A-pose:

- spine/neck/head x > 0 bends forward; y > 0 bends to the body's right; z > 0 turns to the left.
- hip and shoulder x < 0 swing the limb forward, x > 0 backward; left hip/shoulder y < 0 abducts
  (raises sideways), y > 0 adducts (the arm hanging at the side is y = +41.7); knee x > 0 flexes;
  ankle x < 0 dorsiflexes (toes up), left ankle y > 0 inverts (the sole turns inward).
- clavicle y < 0 elevates (left), z < 0 protracts (left).
- the elbow frame: u_x = flexion about the hinge (the rest elbow is already flexed 43 deg, so
  -43 is straight), u_y = twist about the forearm, u_z = the small remaining axis.

Only left and central joints are tabled; a right joint mirrors its left one through the x = 0
plane, which maps an axis-angle (x, y, z) to (x, -y, -z): the same box in a frame with
rows (a_x, -a_y, -a_z).

Two boxes per joint, in the same frame:

- the range of motion (``LIMIT_LO``/``LIMIT_HI``, ``within_limits``): what a person can do, from
  clinical range-of-motion figures measured from the anatomical position (AAOS, "Joint Motion:
  Method of Measuring and Recording", 1965; Soucie et al., "Range of motion measurements:
  reference values and a database for comparison studies", Haemophilia 17, 2011), moved to our
  rest A-pose, which is not the anatomical position: its upper arm is abducted 41.7 deg, its
  elbow flexed 43.2 deg, its knee flexed 10 deg. Real captures (walking, sitting, squatting,
  arms at the sides or overhead) lie inside; a knee bent backwards does not. A box on
  axis-angle components only approximates combined motions (a flexed hip's abduction shows in
  z, a bent knee's twist in y), so inside means plausible, not anatomically checked.
- the sampling prior (``SAMPLE_LO``/``SAMPLE_HI``, ``poses.random_pose``), inside the range of
  motion: it keeps random poses plausible and non-self-penetrating for most bodies (no arms
  into the torso), so it is narrower than anatomy (e.g. the arms stop 7 deg short of the sides).

Neither is enforced on given poses.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.body.spaces import POSE_JOINTS


@dataclass(frozen=True)
class JointLimit:
    """Limits of one joint, degrees per limit-frame axis.

    lo, hi: the range of motion. sample_lo, sample_hi: the sampling prior, inside lo..hi.
    axes: None for the world-aligned frame, or two 3-vectors (first axis, second axis) in world
    coordinates, orthonormalised with the third = cross.
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    sample_lo: tuple[float, float, float]
    sample_hi: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


# The elbow hinge of the mean body's left arm: flexion axis = upper arm x forearm, measured at rest.
_LEFT_ELBOW_AXES = ((-0.746, -0.066, -0.663), (0.511, -0.694, -0.507))
# The mean body's rest A-pose, from the anatomical position (deg): the upper arm hangs 48.3 deg
# below horizontal, the straight arm is elbow u_x = -43.2 (poses.NAMED_POSES_DEG["t_pose"]),
# the thigh leans 4.7 deg forward and the shank 5.2 deg back.
_REST_ARM_ABDUCTION, _REST_ELBOW_FLEXION, _REST_KNEE_FLEXION = 41.7, 43.2, 10.0

# Range of motion, (lo, hi) per axis (deg), from the figures cited in the module docstring:
_RANGE_OF_MOTION: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    # The root is the body's orientation in the world (a capture turns around, lies down).
    "pelvis": ((-180, -180, -180), (180, 180, 180)),
    # Thoracolumbar flexion 80, extension 30-35, lateral flexion 35, rotation 45, shared out
    # lumbar to thoracic (the lumbar spine bends most and turns least).
    "spine1": ((-15, -15, -12), (40, 15, 12)),
    "spine2": ((-10, -12, -15), (25, 12, 15)),
    "spine3": ((-10, -8, -20), (15, 8, 20)),
    # Cervical flexion 50, extension 60-70, lateral flexion 45, rotation 80-85 (neck + head).
    "neck": ((-35, -25, -45), (30, 25, 45)),
    "head": ((-30, -20, -40), (25, 20, 40)),
    # Sternoclavicular elevation 35-45, depression 10, pro-/retraction 25, axial rotation 30+.
    "left_clavicle": ((-30, -40, -25), (30, 10, 25)),
    # Flexion 180, extension 60, abduction 180 (138 beyond the rest), adduction to the side
    # (41.7) and ~40 across the body, internal/external rotation 70/90 (about the humerus,
    # which is mostly the z axis once the arm hangs).
    "left_shoulder": ((-180, -(180 - _REST_ARM_ABDUCTION), -90), (60, _REST_ARM_ABDUCTION + 40, 90)),
    # Flexion 150, hyperextension up to 10; pronation/supination 80/80 (the twist bones of the
    # forearm fold into the elbow joint); carrying-angle laxity of a few degrees.
    "left_elbow": ((-(_REST_ELBOW_FLEXION + 10), -80, -10), (150 - _REST_ELBOW_FLEXION, 80, 10)),
    # World-aligned (the prior's frame), so the box bounds the anatomical ranges along the rest
    # hand's axes: flexion/extension 80/70 about the radio-ulnar axis (-0.43, -0.72, 0.55),
    # pronation/supination 80/80 about the forearm (0.51, -0.69, -0.51) (CMU captures twist
    # the forearm at the wrist), deviation 20/30 about the palm normal (-0.75, -0.07, -0.66).
    "left_wrist": ((-45, -60, -45), (45, 60, 45)),
    # Flexion 120-125 (deep squat), extension 30, abduction 45, adduction 30, rotation 45/45;
    # once the thigh is flexed, its abduction is about z: sitting cross-legged (flexed 85,
    # abducted 35, turned out 40) is z = 58.
    "left_hip": ((-125, -45, -45), (30, 30, 70)),
    # Flexion 160 in a deep squat (thigh on calf), hyperextension up to 10; varus/valgus laxity
    # and the tibia's axial rotation (30-40 with the knee bent).
    "left_knee": ((-(_REST_KNEE_FLEXION + 10), -10, -30), (160 - _REST_KNEE_FLEXION, 10, 30)),
    # Dorsiflexion 20 (40 weight-bearing: lunges, squats), plantarflexion 50, eversion 20,
    # inversion 35, forefoot ab-/adduction 20-25.
    "left_ankle": ((-40, -20, -25), (50, 35, 25)),
}

# The sampling prior (deg): the table random poses were always drawn from, unchanged so that a
# seed gives the same poses as before the range of motion was added.
_SAMPLING: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "pelvis":        ((-15, -10, -40), (15, 10, 40)),
    "spine1":        ((-10, -10, -12), (25, 10, 12)),
    "spine2":        ((-10, -10, -12), (20, 10, 12)),
    "spine3":        ((-10, -8, -10), (15, 8, 10)),
    "neck":          ((-20, -20, -35), (30, 20, 35)),
    "head":          ((-25, -15, -35), (25, 15, 35)),
    "left_clavicle": ((-10, -20, -20), (10, 5, 15)),
    "left_shoulder": ((-110, -110, -60), (45, 35, 60)),
    "left_elbow":    ((-40, -50, -5), (100, 50, 5)),
    "left_wrist":    ((-40, -25, -25), (40, 25, 25)),
    "left_hip":      ((-100, -40, -35), (25, 15, 35)),
    "left_knee":     ((0, -3, -8), (130, 3, 8)),
    "left_ankle":    ((-20, -15, -20), (40, 15, 20)),
}

_LEFT_AND_CENTRAL: dict[str, JointLimit] = {
    name: JointLimit(*_RANGE_OF_MOTION[name], *_SAMPLING[name],
                     axes=_LEFT_ELBOW_AXES if name == "left_elbow" else None)
    for name in _RANGE_OF_MOTION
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


def _build() -> tuple[dict[str, JointLimit], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    limits, frames = {}, []
    for name in POSE_JOINTS:
        left = name.replace("right_", "left_")
        limit = _LEFT_AND_CENTRAL[left]
        frame = _frame(limit)
        if name.startswith("right_"):
            frame = frame @ _MIRROR  # rows (a_x, -a_y, -a_z)
        limits[name] = limit
        frames.append(frame)
    boxes = [np.radians([getattr(limits[n], field) for n in POSE_JOINTS])
             for field in ("lo", "hi", "sample_lo", "sample_hi")]
    lo, hi, sample_lo, sample_hi = boxes
    if (sample_lo < lo).any() or (sample_hi > hi).any() or (lo > hi).any():
        raise ValueError("joint limits table: every sampling box must lie inside its range of motion")
    return limits, np.stack(frames), lo, hi, sample_lo, sample_hi


JOINT_LIMITS, LIMIT_FRAMES, LIMIT_LO, LIMIT_HI, SAMPLE_LO, SAMPLE_HI = _build()
"""JOINT_LIMITS: name -> JointLimit (a right joint shows its left joint's entry, mirrored in
LIMIT_FRAMES). LIMIT_FRAMES (J, 3, 3); LIMIT_LO, LIMIT_HI (J, 3) radians: the range of motion;
SAMPLE_LO, SAMPLE_HI (J, 3) radians: the sampling prior; in POSE_JOINTS order."""


def to_limit_frame(theta: np.ndarray) -> np.ndarray:
    """u = A_j theta_j for poses (..., J, 3) -> (..., J, 3), radians."""
    return np.einsum("jab,...jb->...ja", LIMIT_FRAMES, theta)


def from_limit_frame(u: np.ndarray) -> np.ndarray:
    """theta_j = A_j^T u_j, the inverse of to_limit_frame (the frames are orthonormal)."""
    return np.einsum("jba,...jb->...ja", LIMIT_FRAMES, u)


def within_limits(theta: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """(..., J) bool: whether each joint's rotation lies inside its range of motion (theta
    (..., J, 3) radians; tol radians)."""
    u = to_limit_frame(np.asarray(theta, float))
    return ((u >= LIMIT_LO - tol) & (u <= LIMIT_HI + tol)).all(-1)
