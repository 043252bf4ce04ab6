"""Room for the cloth between the arms and the body along a clip (`nabc model animate --physics`).

Real motion swings the hands against the hips and presses the upper arms to the ribs. A posed
body there leaves no gap, so cloth caught between them has no place outside the body: on the
tests' walk (arms 2 degrees from the body, the forearms 0.6-8 mm from the hips) no frame of a
simulated T-shirt passed the pose gate, with penetration, edges through the body, tangles and
stretch where hand and hip trap the hem. With the arms 15 degrees out (7.5 cm) every frame passed.

`clear_arms` raises each arm, frame by frame, just enough: the rotation of the shoulder joint
about the body's forward axis (in its parent's frame, so it moves with the torso) that keeps the
forearm and the hand (the vertices the elbow and wrist joints carry most) at least
`ArmClearance.distance` from the torso and legs (pelvis, lower spine, hips, knees). Per frame
the angle is bisected (the gap grows with it), then smoothed over time (a running maximum, then
a running mean, both `window_frames` wide, so that every frame keeps at least its own angle and
the arm does not jerk). The angles are reported, per arm; distance 0 plays the clip as it is.

    thetas, report = clear_arms(sim_body, thetas, ArmClearance())
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.config import doc_field

from .motion import SimBody

SIDES = ("left", "right")
CORE_JOINTS = ("pelvis", "spine1", "spine2", "left_hip", "right_hip", "left_knee", "right_knee")


@dataclass(frozen=True, kw_only=True)
class ArmClearance:
    """How far the arms keep from the body along a clip (budgets in frames and degrees)."""

    distance: float = doc_field(
        "m the forearms and hands keep from the torso and legs (0: the clip as it is). A fitted T-shirt along the "
        "tests' walk (`benchmarks/physics_animate.py`), frames passing the pose gate: 2 s, 3 cm (arms raised 7 "
        "deg) 20 of 120, 5 cm (10 deg) 114 of 120; 4 s, 6 cm (11-12 deg) 223 of 240 (the rest by the stretch "
        "gate, 1.757 against 1.75), 8 cm (16 deg) 240 of 240", 0.08)
    max_degrees: float = doc_field("the largest raise of an arm; a frame not clear by then keeps this", 30.0)
    bisections: int = doc_field("bisection steps per frame (30 deg / 2^6: half a degree)", 6)
    window_frames: int = doc_field("frames of the running maximum and of the running mean over the angles", 31)

    def __post_init__(self) -> None:
        if self.distance < 0 or not 0 < self.max_degrees <= 90 or self.bisections < 1 or self.window_frames < 1:
            raise ValueError("ArmClearance: distance >= 0, 0 < max_degrees <= 90, bisections >= 1, window_frames >= 1")


def _joint_ids() -> tuple[dict[str, int], np.ndarray]:
    from model.body.spaces import POSE_JOINTS

    ids = {n: i for i, n in enumerate(POSE_JOINTS)}
    return ids, np.array([ids[n] for n in CORE_JOINTS])


def arm_gaps(body: SimBody, thetas: np.ndarray) -> np.ndarray:
    """(T, 2) m: per frame of thetas (T, J, 3), the smallest distance from the left and the right
    forearm and hand to the torso and legs of the posed body (vertices by their largest skinning
    weight)."""
    from scipy.spatial import cKDTree

    ids, core = _joint_ids()
    dominant = np.asarray(body.skin_weights).argmax(1)
    in_core = np.isin(dominant, core)
    arms = [np.isin(dominant, [ids[f"{s}_elbow"], ids[f"{s}_wrist"]]) for s in SIDES]
    vertices = body.pose(np.asarray(thetas, np.float64))[0]
    gaps = np.empty((len(vertices), 2))
    for t, v in enumerate(vertices):
        tree = cKDTree(v[in_core])
        gaps[t] = [tree.query(v[arm])[0].min() for arm in arms]
    return gaps


def raise_arms(thetas: np.ndarray, degrees: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """thetas (T, J, 3) with each shoulder turned by degrees (T, 2) (left, right) about the
    forward axis (our Y) of its parent's frame, in the direction signs (2,) (+1 or -1)."""
    from scipy.spatial.transform import Rotation

    ids, _ = _joint_ids()
    out = np.array(thetas, np.float64, copy=True)
    for k, side in enumerate(SIDES):
        j = ids[f"{side}_shoulder"]
        turn = Rotation.from_rotvec(np.radians(degrees[:, k] * signs[k])[:, None] * np.array([0.0, 1.0, 0.0]))
        out[:, j] = (turn * Rotation.from_rotvec(out[:, j])).as_rotvec()
    return out


def _outward_signs(body: SimBody, thetas: np.ndarray, gaps: np.ndarray, degrees: float) -> np.ndarray:
    """(2,) the direction of each arm's turn that opens its gap: both tried on the clip's frame
    where the arms are closest (gaps (T, 2), `arm_gaps` of thetas)."""
    frame, turn = thetas[[int(gaps.min(1).argmin())]], np.full((1, 2), degrees)
    plus = arm_gaps(body, raise_arms(frame, turn, np.ones(2)))[0]
    minus = arm_gaps(body, raise_arms(frame, turn, -np.ones(2)))[0]
    return np.where(plus >= minus, 1.0, -1.0)


def clear_arms(body: SimBody, thetas: np.ndarray, cfg: ArmClearance = ArmClearance()) -> tuple[np.ndarray, dict]:
    """(thetas with the arms raised where needed, report) for a clip thetas (T, J, 3) on body (a
    posable SimBody): the module doc's rule. report: distance, per arm the largest and the median
    raise (deg) and the frames raised, the smallest gap before and after (m), frames still closer
    than the distance at max_degrees, and the raise per frame (T, 2) deg."""
    from scipy.ndimage import maximum_filter1d, uniform_filter1d

    thetas = np.asarray(thetas, np.float64)
    before = arm_gaps(body, thetas)
    need = before < cfg.distance
    degrees, signs = np.zeros(before.shape), np.ones(2)
    if need.any():
        signs = _outward_signs(body, thetas, before, 0.5 * cfg.max_degrees)
        lo, hi = np.zeros(before.shape), np.where(need, cfg.max_degrees, 0.0)
        for _ in range(cfg.bisections):  # the gap grows with the angle: keep hi clear, lo not
            mid = 0.5 * (lo + hi)
            clear = arm_gaps(body, raise_arms(thetas, mid, signs)) >= cfg.distance
            hi, lo = np.where(need & clear, mid, hi), np.where(need & ~clear, mid, lo)
        wide = maximum_filter1d(hi, cfg.window_frames, axis=0, mode="nearest")
        # the running mean of the running maxima is >= each frame's own angle (up to rounding)
        degrees = np.maximum(uniform_filter1d(wide, cfg.window_frames, axis=0, mode="nearest"), hi)
    out = raise_arms(thetas, degrees, signs) if need.any() else thetas
    after = arm_gaps(body, out) if need.any() else before
    return out, {"distance_m": cfg.distance, "min_gap_before_m": np.round(before.min(0), 4).tolist(),
                 "min_gap_after_m": np.round(after.min(0), 4).tolist(),
                 "raised_frames": (degrees > 1e-6).sum(0).tolist(),
                 "max_degrees": np.round(degrees.max(0), 2).tolist(),
                 "median_degrees": np.round(np.median(degrees, 0), 2).tolist(),
                 "frames_not_cleared": int((after < cfg.distance - 1e-4).any(1).sum()),
                 "signs": signs.tolist(), "degrees": np.round(degrees, 3).tolist()}
