"""Mapping imported panels from their source body's frame onto the body they are dressed on.

A GarmentCode file places panels around its own body: the current format's body stands with its
soles at height 0 (cm, Y up), the 2021 templates' SMPL body has its soles near -1.12 m, and other
tools use other frames. Nothing in the file says which, so the source body's landmarks are
ESTIMATED from the pattern's own layout (layout.py tells torso / arm / leg / head panels apart):
- neck base height = the top of the torso panels, if the garment is an upper one (it has sleeves,
  a hood, or a horizontal seam between torso panels near their top: a shoulder seam); a bodice's
  neck point sits at the neck base. Otherwise the top of the torso (or leg) panels is the waist.
- midline x = the centre of the torso (else leg) panels' x-range; torso centre y = the centre of
  their y-range (front panels in front, back panels behind the body).
- per arm: the sleeve's cap (its edges sewn to the bodice) and its direction from the cap to the
  sleeve panels' centroid.
Target landmarks come from the body (frames.complete_landmarks): neck_base or waist height,
pelvis x, the torso's joints' mean y, shoulder joints and shoulder -> wrist directions.

The map is per axis p' = scale * p + shift, least squares over the landmark pairs of that axis
(`fit_axis`); with one pair per axis (what the estimates above give) the scale is 1, i.e. the
pattern keeps its own proportions: scaling the layout without the panels would open its seams.
Each panel moves rigidly (its centroid follows the map). Sleeves are then turned about the
(mapped) middle of their cap until their direction is the target's shoulder -> wrist, so T-pose
sleeves hang along an A-pose arm; the cap stays where the map put it, next to the armhole it is
sewn to (snapping it onto the shoulder joint would put a one-piece flat sleeve, whose cap lies in
its own plane off the arm's axis, through the arm). Only frame-"body" panels move; ours are
body-relative already.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from core.rotations import matrix_to_rotvec, rotvec_to_matrix

from .frames import complete_landmarks
from .layout import edge_points_3d, group_axis, panel_parts, placed_outline
from .model import Pattern

SHOULDER_SEAM = (0.10, 0.8)
"""A seam between a front- and a back-facing torso panel within 0.10 m of the torso top whose
chord is >= 0.8 horizontal is a shoulder seam."""


@dataclasses.dataclass(frozen=True)
class FrameMap:
    """p' = scale * p + shift per axis (metres); `pairs` names the landmark pairs it was fitted to."""

    scale: np.ndarray
    shift: np.ndarray
    pairs: dict

    def __call__(self, p: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(p, float) + self.shift


def fit_axis(src, dst, scale_range=(0.85, 1.15), min_spread: float = 0.2) -> tuple[float, float]:
    """(scale, shift) minimising sum (scale * src + shift - dst)^2 over matched landmark values
    (metres). Fewer than two values, or values spread less than `min_spread`, fit a shift only;
    the scale is clamped to `scale_range` (a garment is not made for a body half its size)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if len(src) == 0:
        return 1.0, 0.0
    if len(src) < 2 or np.ptp(src) < min_spread:
        return 1.0, float(np.mean(dst - src))
    a = float(np.clip(np.polyfit(src, dst, 1)[0], *scale_range))
    return a, float(np.mean(dst - a * src))


def _is_upper(pattern: Pattern, parts: Mapping[str, str], top: float) -> bool:
    """Sleeves, a hood, or a shoulder seam: a horizontal seam near the top joining a front-facing
    and a back-facing torso panel (not a skirt's hip seam between neighbouring panels)."""
    if any(v.startswith("arm") or v == "head" for v in parts.values()):
        return True
    for st in pattern.stitches:
        pa, pb = pattern.panel(st.a.panel), pattern.panel(st.b.panel)
        if not parts[pa.name] == parts[pb.name] == "torso":
            continue
        na, nb = (rotvec_to_matrix(p.placement.rotation)[:, 2] for p in (pa, pb))
        e = edge_points_3d(pa, st.a.edge)
        chord = e[-1] - e[0]
        L = float(np.linalg.norm(chord))
        if (L > 0.03 and na @ nb < -0.5 and np.hypot(chord[0], chord[1]) >= SHOULDER_SEAM[1] * L
                and e[:, 2].max() >= top - SHOULDER_SEAM[0]):
            return True
    return False


def _arm_axis(pattern: Pattern, parts: Mapping[str, str], side: str, pts: Mapping[str, np.ndarray]):
    """(inner end (3,), direction (3,)) of one arm's sleeve panels: from the middle of their cap
    (the edges sewn to non-arm panels) towards their centroid -- short sleeves are wider than long,
    so their principal direction would run across the arm; without a cap, that direction."""
    P = np.concatenate([pts[n] for n in pts if parts[n] == side])
    cap = []
    for st in pattern.stitches:
        for mine, other in ((st.a, st.b), (st.b, st.a)):
            if parts.get(mine.panel) == side and not parts.get(other.panel, "").startswith("arm"):
                cap.append(edge_points_3d(pattern.panel(mine.panel), mine.edge))
    if cap:
        inner = np.concatenate(cap).mean(0)
        d = P.mean(0) - inner
        if np.linalg.norm(d) > 0.02:
            return inner, d / np.linalg.norm(d)
    c, d = group_axis(P, vertical=False)
    return c + d * float(((P - c) @ d).min()), d


def estimate_source_landmarks(pattern: Pattern, parts: Mapping[str, str] | None = None) -> dict:
    """Estimated source-body landmarks of the frame-"body" panels (see the module docstring):
    {"kind": "upper" | "lower", "top_z", "midline_x", "centre_y" (m), "arm_l"/"arm_r":
    (inner end (3,), direction (3,))} in the pattern's own frame."""
    parts = parts or panel_parts(pattern)
    pts = {p.name: placed_outline(p) for p in pattern.panels if p.placement.frame == "body"}
    core = [pts[n] for n in pts if parts[n] == "torso"] or [pts[n] for n in pts if parts[n].startswith("leg")] \
        or list(pts.values())
    core = np.concatenate(core)
    top = float(core[:, 2].max())
    out = {"kind": "upper" if _is_upper(pattern, parts, top) else "lower", "top_z": top,
           "midline_x": float(0.5 * (core[:, 0].min() + core[:, 0].max())),
           "centre_y": float(0.5 * (core[:, 1].min() + core[:, 1].max()))}
    for side in ("arm_l", "arm_r"):
        if any(parts[n] == side for n in pts):
            out[side] = _arm_axis(pattern, parts, side, pts)
    return out


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector a to unit vector b."""
    v, c = np.cross(a, b), float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.eye(3) if c > 0 else rotvec_to_matrix(np.pi * np.cross(a, [0.0, 1.0, 0.0]) /
                                                        max(np.linalg.norm(np.cross(a, [0.0, 1.0, 0.0])), 1e-12))
    return rotvec_to_matrix(v / s * np.arctan2(s, c))


def fit_frame_map(src: Mapping, landmarks: Mapping) -> FrameMap:
    """The per-axis map of estimated source landmarks `src` onto completed target `landmarks`."""
    lm = landmarks
    top_target = "neck_base" if src["kind"] == "upper" else "waist"
    centre_y = float(np.mean([lm[k][1] for k in ("pelvis", "neck_base", "hip_l", "hip_r")]))
    pairs = {"x": [("midline", src["midline_x"], float(lm["pelvis"][0]))],
             "y": [("torso centre", src["centre_y"], centre_y)],
             "z": [(f"top of the garment -> {top_target}", src["top_z"], float(lm[top_target][2]))]}
    fits = [fit_axis([s for _, s, _ in pairs[a]], [d for _, _, d in pairs[a]]) for a in "xyz"]
    return FrameMap(np.array([f[0] for f in fits]), np.array([f[1] for f in fits]), pairs)


def map_onto_body(pattern: Pattern, landmarks: Mapping) -> tuple[Pattern, dict]:
    """`pattern` with its frame-"body" panels moved onto the body of `landmarks` (name -> (3,)).
    Returns (pattern, info): info has the estimated source landmarks, the fitted map and the
    mean displacement per panel (m). Patterns without frame-"body" panels come back unchanged."""
    if not any(p.placement.frame == "body" for p in pattern.panels):
        return pattern, {}
    lm = complete_landmarks(landmarks)
    parts = panel_parts(pattern)
    src = estimate_source_landmarks(pattern, parts)
    fmap = fit_frame_map(src, lm)
    arms = {}
    for side in ("arm_l", "arm_r"):
        if side in src:
            end, d = src[side]
            s = side[-1]
            D = lm[f"wrist_{s}"] - lm[f"shoulder_{s}"]
            D = D / np.linalg.norm(D)
            arms[side] = (fmap(end), _rotation_between(d, D))
    panels, moved = [], {}
    for p in pattern.panels:
        if p.placement.frame != "body":
            panels.append(p)
            continue
        c = placed_outline(p).mean(0)
        R = rotvec_to_matrix(p.placement.rotation)
        T = np.asarray(p.placement.translation) + fmap(c) - c
        if parts[p.name] in arms:  # turn the sleeve about its (mapped) cap top onto the target arm
            end, Ra = arms[parts[p.name]]
            R, T = Ra @ R, end + Ra @ (T - end)
        pl = dataclasses.replace(p.placement, rotation=tuple(matrix_to_rotvec(R)), translation=tuple(T))
        q = dataclasses.replace(p, placement=pl)
        moved[p.name] = round(float(np.linalg.norm(placed_outline(q).mean(0) - c)), 4)
        panels.append(q)
    info = {"source_kind": src["kind"], "source_top_z": round(src["top_z"], 4),
            "frame_scale": [round(float(v), 4) for v in fmap.scale],
            "frame_shift": [round(float(v), 4) for v in fmap.shift], "panel_shift": moved}
    return dataclasses.replace(pattern, panels=tuple(panels)), info
