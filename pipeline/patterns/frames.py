"""Body landmarks and the per-part frames panels are placed in.

Landmarks are 3-D points in the body frame (metres, Z up, -Y forward, +X the body's left). The
required set is `REQUIRED_LANDMARKS`; `complete_landmarks` adds derived ones (waist level points).
A frame is (root (3,), axes (3, 3) with columns x, y, z): z runs along the body part towards its
root (up the torso, from wrist to shoulder, from ankle to hip), y is the body's backward direction
made orthogonal to z, x = y cross z (the body's left for torso and legs, the outer/upper side of
the left arm). Mirroring the body in X maps frame `*_l` onto `*_r` with x flipped, so a placement
mirrors by negating its x components.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

REQUIRED_LANDMARKS = ("pelvis", "neck_base", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
                      "wrist_l", "wrist_r", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r")
DERIVED_LANDMARKS = ("waist", "waist_l", "waist_r", "origin")
LANDMARK_NAMES = REQUIRED_LANDMARKS + DERIVED_LANDMARKS

# frame name -> (root landmark, landmark the z axis starts from); z = root - start
FRAMES = {"body": None, "torso": ("neck_base", "pelvis"), "arm_l": ("shoulder_l", "wrist_l"),
          "arm_r": ("shoulder_r", "wrist_r"), "leg_l": ("hip_l", "ankle_l"), "leg_r": ("hip_r", "ankle_r")}
FRAME_ROOT = {"body": "origin", "torso": "pelvis", "arm_l": "shoulder_l", "arm_r": "shoulder_r",
              "leg_l": "hip_l", "leg_r": "hip_r"}
WAIST_FRACTION = 0.38
"""The natural waist lies this fraction of the way from the pelvis joint to the neck base
(anthropometric averages: hip joints ~0.50 H, waist ~0.62 H, neck base ~0.82 H)."""


def mirror_name(name: str | None) -> str | None:
    """Swap a trailing _l/_r (landmarks, frames, panels); other names are unchanged."""
    if name is None:
        return None
    if name.endswith("_l"):
        return name[:-2] + "_r"
    if name.endswith("_r"):
        return name[:-2] + "_l"
    return name


def complete_landmarks(landmarks: Mapping[str, object], waist_z: float | None = None) -> dict[str, np.ndarray]:
    """Required landmarks as float arrays (3,) plus the derived ones; KeyError names a missing one.

    waist_z: the measured waist's height (body frame z), if known: the waist landmark is then the
    point at that height on the pelvis -> neck base line, else WAIST_FRACTION of the way up it."""
    missing = [k for k in REQUIRED_LANDMARKS if k not in landmarks]
    if missing:
        raise KeyError(f"missing body landmarks: {missing}")
    lm = {k: np.asarray(v, float).reshape(3) for k, v in landmarks.items()}
    spine = lm["neck_base"] - lm["pelvis"]
    fraction = WAIST_FRACTION if waist_z is None else float(np.clip((waist_z - lm["pelvis"][2]) / spine[2], 0.05, 0.8))
    lm["waist"] = lm["pelvis"] + fraction * spine
    rise = lm["waist"] - lm["pelvis"]
    lm["waist_l"], lm["waist_r"] = lm["hip_l"] + rise, lm["hip_r"] + rise
    lm["origin"] = np.zeros(3)
    return lm


def frame_axes(frame: str, lm: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(root (3,), axes (3, 3), columns x y z) of a named frame from completed landmarks."""
    if frame not in FRAMES:
        raise KeyError(f"unknown frame {frame!r} (one of {sorted(FRAMES)})")
    root = lm[FRAME_ROOT[frame]]
    if FRAMES[frame] is None:
        return root, np.eye(3)
    top, bottom = FRAMES[frame]
    z = lm[top] - lm[bottom]
    z = z / np.linalg.norm(z)
    y = np.array([0.0, 1.0, 0.0]) - z[1] * z
    y = y / np.linalg.norm(y)
    return root, np.stack([np.cross(y, z), y, z], axis=1)


def nominal_landmarks(m: Mapping[str, float]) -> dict[str, np.ndarray]:
    """A plausible A-pose skeleton (arms 45 deg down) from a measurement dict, feet at z = 0.

    For exporting patterns without a body and for tests; the box mesh uses the real body's joints.
    Proportions are anthropometric averages scaled by height, inseam, hips and shoulder width."""
    h, inseam = m["height"], m["inseam"]
    hip_z = inseam + 0.045 * h
    hip_x = 0.085 * m["hips"]
    sh_x, sh_z = 0.5 * m["shoulder_width"] - 0.025, 0.815 * h
    lm = {"pelvis": (0.0, 0.0, hip_z + 0.02), "neck_base": (0.0, 0.01, 0.825 * h)}
    arm = np.array([np.sin(np.pi / 4), 0.0, -np.cos(np.pi / 4)])
    knee_z, ankle_z = 0.285 * h, 0.045 * h
    for s, sign in (("l", 1.0), ("r", -1.0)):
        shoulder = np.array([sign * sh_x, 0.01, sh_z])
        mirror = np.array([sign, 1.0, 1.0])
        lm[f"shoulder_{s}"] = shoulder
        lm[f"elbow_{s}"] = shoulder + 0.46 * m["arm_length"] * arm * mirror
        lm[f"wrist_{s}"] = shoulder + m["arm_length"] * arm * mirror
        lm[f"hip_{s}"] = (sign * hip_x, 0.0, hip_z)
        lm[f"knee_{s}"] = (sign * hip_x * 0.95, -0.01, knee_z)
        lm[f"ankle_{s}"] = (sign * hip_x * 0.9, 0.01, ankle_z)
    return complete_landmarks(lm)


def panel_transform(placement, lm: Mapping[str, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """World transform of a panel's (u, v, 0) plane: p = T + Q @ (u, v, 0); Q (3, 3), T (3,).

    `lm` are completed landmarks; None is allowed only for frame "body" without an anchor."""
    from core.rotations import rotvec_to_matrix

    if lm is None:
        if placement.frame != "body" or placement.anchor not in (None, "origin"):
            raise KeyError(f"placement in frame {placement.frame!r} at {placement.anchor!r} needs body landmarks")
        root, F = np.zeros(3), np.eye(3)
    else:
        root, F = frame_axes(placement.frame, lm)
    origin = root if placement.anchor is None else (lm[placement.anchor] if lm is not None else np.zeros(3))
    Q = F @ rotvec_to_matrix(placement.rotation)
    return Q, origin + F @ np.asarray(placement.translation, float)


# Our landmark -> the body model's pose-joint name (model.body.spaces.POSE_JOINTS, Anny bones).
BODY_JOINT_LANDMARKS = {
    "pelvis": "pelvis", "neck_base": "neck", "shoulder_l": "left_shoulder", "shoulder_r": "right_shoulder",
    "elbow_l": "left_elbow", "elbow_r": "right_elbow", "wrist_l": "left_wrist", "wrist_r": "right_wrist",
    "hip_l": "left_hip", "hip_r": "right_hip", "knee_l": "left_knee", "knee_r": "right_knee",
    "ankle_l": "left_ankle", "ankle_r": "right_ankle"}


def landmarks_from_joints(joint_names, joints) -> dict[str, np.ndarray]:
    """Landmarks from a body's joints (J, 3) named `joint_names` (model.body's POSE_JOINTS)."""
    index = {n: i for i, n in enumerate(joint_names)}
    j = np.asarray(joints, float)
    return complete_landmarks({k: j[index[v]] for k, v in BODY_JOINT_LANDMARKS.items()})
