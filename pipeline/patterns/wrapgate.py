"""Gate: every panel of a box mesh must be wrapped around the body part it belongs to.

A panel's part comes from layout.panel_parts (its placement frame for ours, its layout for
imported ones). Each part has an axis segment from the body's landmarks (metres, Z up):
  torso  pelvis -> neck base; allowed from the ankles (skirts, dresses) to 0.12 m above the neck
  head   the torso direction from the neck base; allowed 0.15 m below to 0.45 m above it (hoods)
  arm_*  shoulder -> wrist; allowed 0.15 m inside the shoulder to 0.12 m past the wrist
  leg_*  hip -> ankle; allowed from 0.12 m above the waist to 0.12 m below the ankle
and a reach (largest distance from the axis: GarmentCode's flat layouts sit far out). Below a torso
panel's top the reach grows by `flare_slope` per metre down, so a flared or circle skirt rolled
onto a cone (placement.SIN_MAX, ~58 deg) still counts as around the torso. Figures per panel:
  inside  fraction of its vertices within the part's axial span and reach
  facing  area fraction of its triangles whose normal points away from the axis (the panel's
          right side faces outwards, not into the body)
A panel fails if inside < `min_inside` or facing < `min_facing`; the reason names the panel, its
part and the figure.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .frames import complete_landmarks
from .layout import panel_parts


@dataclass(frozen=True, kw_only=True)
class WrapGateConfig:
    """Thresholds of `wrap_issues`."""

    min_inside: float = 0.9
    """Smallest fraction of a panel's vertices within its part's span and reach."""
    min_facing: float = 0.5
    """Smallest area fraction of a panel's triangles facing away from its part's axis."""
    reach: Mapping[str, float] = field(default_factory=lambda: {"torso": 0.7, "head": 0.35, "arm": 0.3,
                                                                "leg": 0.45})
    """Largest distance (m) of a panel vertex from its part's axis, per part kind."""
    flare_slope: float = 1.7
    """Extra torso reach per metre below the panel's top (tan 60 deg: steeper than the box mesh's
    steepest skirt cone)."""


def part_axes_on_body(landmarks: Mapping) -> dict[str, tuple[np.ndarray, np.ndarray, float, float]]:
    """Per part: (start a (3,), unit direction d (3,), lowest s, highest s) with s = (x - a) . d
    the allowed axial span (metres)."""
    lm = complete_landmarks(landmarks)
    up = lm["neck_base"] - lm["pelvis"]
    L = float(np.linalg.norm(up))
    d = up / L
    ankles = min(float((lm[k] - lm["pelvis"]) @ d) for k in ("ankle_l", "ankle_r"))
    out = {"torso": (lm["pelvis"], d, ankles - 0.1, L + 0.12), "head": (lm["neck_base"], d, -0.15, 0.45)}
    for s in ("l", "r"):
        for part, a, b, lo in ((f"arm_{s}", f"shoulder_{s}", f"wrist_{s}", -0.15),
                               (f"leg_{s}", f"hip_{s}", f"ankle_{s}", None)):
            ab = lm[b] - lm[a]
            n = float(np.linalg.norm(ab))
            if lo is None:  # trouser tops reach above the waist
                lo = -float(np.linalg.norm(lm[f"waist_{s}"] - lm[a])) - 0.12
            out[part] = (lm[a], ab / n, lo, n + 0.12)
    return out


def wrap_figures(box, parts: Mapping[str, str], landmarks: Mapping,
                 config: WrapGateConfig = WrapGateConfig()) -> dict[str, dict]:
    """Per panel of `box` (a BoxMesh): {"part", "inside", "facing"} (see the module docstring)."""
    axes = part_axes_on_body(landmarks)
    X, F = box.vertices, box.faces
    face_panel = box.panel_id[F[:, 0]]
    fn = 0.5 * np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])   # area-weighted normals
    fc = X[F].mean(1)
    out = {}
    for k, name in enumerate(box.panel_names):
        part = parts[name]
        a, d, lo, hi = axes[part]
        reach = config.reach[part.split("_")[0]]
        rel = X[box.panel_id == k] - a
        s = rel @ d
        r = np.linalg.norm(rel - s[:, None] * d, axis=1)
        if part == "torso":
            reach = reach + config.flare_slope * (s.max() - s)
        inside = float(np.mean((s >= lo) & (s <= hi) & (r <= reach)))
        sel = face_panel == k
        rc = fc[sel] - a
        radial = rc - (rc @ d)[:, None] * d
        area = np.linalg.norm(fn[sel], axis=1)
        out_facing = np.einsum("ij,ij->i", fn[sel], radial) > 0
        facing = float(area[out_facing].sum() / max(area.sum(), 1e-300))
        out[name] = {"part": part, "inside": round(inside, 4), "facing": round(facing, 4)}
    return out


def wrap_issues(pattern, box, landmarks: Mapping, config: WrapGateConfig = WrapGateConfig()
                ) -> tuple[list[str], dict[str, float | str]]:
    """(reasons, metrics) of the wrap gate for a box mesh of `pattern` on a body's `landmarks`.
    reasons is empty when every panel wraps its part; metrics: wrap_min_inside, wrap_min_facing
    (the worst panel's figures) and wrap_worst_panel."""
    figs = wrap_figures(box, panel_parts(pattern), landmarks, config)
    reasons = []
    for name, f in figs.items():
        if f["inside"] < config.min_inside:
            reasons.append(f"panel '{name}' is not around its body part ({f['part']}): only {100 * f['inside']:.0f}% "
                           f"of its vertices lie within the {f['part']} span and reach (need "
                           f"{100 * config.min_inside:.0f}%)")
        if f["facing"] < config.min_facing:
            reasons.append(f"panel '{name}' faces into its body part ({f['part']}): only {100 * f['facing']:.0f}% of "
                           f"its area faces outwards (need {100 * config.min_facing:.0f}%)")
    worst = min(figs, key=lambda n: (min(figs[n]["inside"], figs[n]["facing"]), n))
    metrics = {"wrap_min_inside": min(f["inside"] for f in figs.values()),
               "wrap_min_facing": min(f["facing"] for f in figs.values()), "wrap_worst_panel": worst}
    return reasons, metrics
