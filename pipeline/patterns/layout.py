"""Which body part each panel dresses, read from the pattern itself (no body needed).

Our own panels say it with their placement frame (torso, arm_l, ...). Imported GarmentCode panels
are all in frame "body", so their part is estimated from the pattern's own layout, in this order:
1. name tokens: "sleeve"/"arm" -> arm, "hood" -> head, "pant"/"trouser"/"leg" -> leg ("torso",
   "skirt", ... stay torso). GarmentCode's panel *labels* are not used for legs: it labels skirt
   panels "leg" too.
2. cuffs (name "cuff") take the part of the panels they are sewn to.
3. leg pairs without a telling name (the 2021 templates call trouser panels "Lfront", "Rback"):
   two panels on the same side of the garment's midline (by their centroids) sewn to each other by at least two
   separate, long, mostly vertical seams (inseam and outseam) form a leg; a torso half sewn to its
   neighbour by a side seam and a (horizontal) shoulder seam does not, nor do skirt panels whose
   side seam is split into pieces at a corner. A panel sewn to itself by such a seam, on one side,
   is a one-piece leg.
4. everything else is torso.
Sides come from the name where it says so (left/right, _l/_r), else from the panel's centroid
relative to the midline (+x is the body's left).

Positions are the rigid placement of each panel (metres, Z up, -Y forward) in whatever frame the
pattern uses; only relative positions matter here.
"""
from __future__ import annotations

import re
from typing import Mapping

import numpy as np

from . import curves
from .frames import panel_transform
from .model import Panel, Pattern

PARTS = ("torso", "head", "arm_l", "arm_r", "leg_l", "leg_r")
FRAME_PART = {"torso": "torso", "arm_l": "arm_l", "arm_r": "arm_r", "leg_l": "leg_l", "leg_r": "leg_r"}
ARM_WORDS, HEAD_WORDS, LEG_WORDS = ("sleeve", "arm"), ("hood", "head"), ("pant", "trouser", "leg")
SIDE_OFFSET = 0.04
"""A panel whose centroid is this far (m) from the midline lies on one side (flat trouser panels
laid out in front of a leg may reach across the midline with their crotch extension)."""
VERTICAL_SEAM = (0.15, 0.7)
"""A seam counts as a long vertical one if its chord is at least 0.15 m and |dz| >= 0.7 chord."""


def placed_outline(panel: Panel, lm=None, n: int = 8) -> np.ndarray:
    """The panel's outline in 3-D (K, 3) metres: `n` samples per edge, rigid placement (no wrap).
    `lm` are completed landmarks (None for frame "body" panels)."""
    Q, T = panel_transform(panel.placement, lm)
    pts = np.concatenate([curves.dense_edge(*panel.edge_endpoints(i), e, n)[:-1] for i, e in enumerate(panel.edges)])
    return T + np.c_[pts, np.zeros(len(pts))] @ Q.T


def edge_points_3d(panel: Panel, i: int, lm=None, n: int = 8) -> np.ndarray:
    """Samples (n + 1, 3) of edge `i` of a panel in 3-D (rigid placement)."""
    Q, T = panel_transform(panel.placement, lm)
    pts = curves.dense_edge(*panel.edge_endpoints(i), panel.edges[i], n)
    return T + np.c_[pts, np.zeros(len(pts))] @ Q.T


def _words(panel: Panel) -> str:
    return re.sub(r"[^a-z]+", " ", panel.name.lower())


def _token_part(panel: Panel) -> str | None:
    w = _words(panel)
    if any(t in w for t in ARM_WORDS) or panel.label == "arm":
        return "arm"
    if any(t in w for t in HEAD_WORDS):
        return "head"
    if any(t in w for t in LEG_WORDS):
        return "leg"
    if "cuff" in w:
        return "cuff"
    return None


def _name_side(name: str) -> str | None:
    """'l' or 'r' where the name says it (a word left/right, or a trailing _l/_r), else None."""
    words = re.split(r"[^a-z]+", name.lower())
    if "left" in words or words[-1] == "l":
        return "l"
    if "right" in words or words[-1] == "r":
        return "r"
    return None


def _is_vertical_seam(a: np.ndarray) -> bool:
    chord = a[-1] - a[0]
    L = float(np.linalg.norm(chord))
    return L >= VERTICAL_SEAM[0] and abs(chord[2]) >= VERTICAL_SEAM[1] * L


def _seam_groups(edges: set[int], n: int) -> int:
    """How many separate seams a set of edge indices of one n-edge panel forms: consecutive edges
    (a seam split at a corner, as GarmentCode writes curved side seams) count once."""
    return sum(1 for i in edges if (i - 1) % n not in edges) if len(edges) < n else 1


def _leg_panels(pattern: Pattern, outlines, undecided: set[str], mid: float) -> set[str]:
    """Undecided one-sided panels sewn into a tube by >= 2 separate vertical seams (step 3)."""
    side = {}
    for name in undecided:
        x = outlines[name][:, 0].mean() - mid
        if abs(x) > SIDE_OFFSET:
            side[name] = np.sign(x)
    seams: dict[tuple[str, str], set[int]] = {}
    for st in pattern.stitches:
        a, b = st.a.panel, st.b.panel
        if a not in side or b not in side or side[a] != side[b]:
            continue
        if _is_vertical_seam(edge_points_3d(pattern.panel(a), st.a.edge)):
            key = tuple(sorted((a, b)))
            first = st.a if st.a.panel == key[0] else st.b  # count edges on the pair's first panel
            seams.setdefault(key, set()).add(first.edge)
            if a == b:  # a self-seam closes a tube alone: count both of its edges
                seams[key].add(st.b.edge)
    return {n for key, edges in seams.items()
            if _seam_groups(edges, len(pattern.panel(key[0]).edges)) >= 2 for n in key}


def panel_parts(pattern: Pattern) -> dict[str, str]:
    """Body part (one of PARTS) of every panel, by frame for ours, by layout for imported ones."""
    parts, undecided = {}, set()
    outlines = {p.name: placed_outline(p) for p in pattern.panels if p.placement.frame == "body"}
    for p in pattern.panels:
        if p.placement.frame != "body":
            parts[p.name] = FRAME_PART[p.placement.frame]
            continue
        tok = _token_part(p)
        if tok is None:
            undecided.add(p.name)
        parts[p.name] = tok or "torso"
    if outlines:
        # garments are near-symmetric about the body's midline; sleeves and hoods do not set it
        core = [o for n, o in outlines.items() if parts[n] not in ("arm", "head")] or list(outlines.values())
        allx = np.concatenate([o[:, 0] for o in core])
        mid = 0.5 * (allx.min() + allx.max())
        for name in _leg_panels(pattern, outlines, undecided, mid):
            parts[name] = "leg"
        for st in pattern.stitches:  # cuffs join what they are sewn to
            for a, b in ((st.a.panel, st.b.panel), (st.b.panel, st.a.panel)):
                if parts.get(a) == "cuff" and parts.get(b) in ("arm", "leg"):
                    parts[a] = parts[b]
        for name, o in outlines.items():
            part = "torso" if parts[name] == "cuff" else parts[name]
            if part in ("arm", "leg"):
                part += "_" + (_name_side(name) or ("l" if o[:, 0].mean() >= mid else "r"))
            parts[name] = part
    return parts


def group_axis(points: np.ndarray, vertical: bool) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), unit direction (3,)) of a group of panel points (K, 3): vertical through the
    centre for torso, head and legs; the principal direction (pointing away from the midline x = 0
    side of the centre) for arms."""
    c = points.mean(0)
    if vertical:  # the bounding-box centre: a smaller front panel must not pull the axis forward
        c[:2] = 0.5 * (points[:, :2].min(0) + points[:, :2].max(0))
        return c, np.array([0.0, 0.0, 1.0])
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    d = vt[0]
    return c, d if d[0] * c[0] >= 0 else -d


def part_axes(pattern: Pattern, parts: Mapping[str, str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Axis (centre, direction) of every part's group of frame-"body" panels, in the pattern's frame.
    The torso and head axes share the torso's centre in x and y (a hood hangs behind the head)."""
    groups: dict[str, list[np.ndarray]] = {}
    for p in pattern.panels:
        if p.placement.frame == "body":
            groups.setdefault(parts[p.name], []).append(placed_outline(p))
    axes = {k: group_axis(np.concatenate(v), vertical=not k.startswith("arm")) for k, v in groups.items()}
    if "torso" in axes and "head" in axes:
        c = axes["torso"][0].copy()
        c[2] = axes["head"][0][2]
        axes["head"] = (c, axes["head"][1])
    return axes


def min_corner_angle(pattern: Pattern, n: int = 64) -> float:
    """Smallest interior angle (degrees) of a convex corner between consecutive edges of any panel
    (counter-clockwise outlines): no triangulation of that panel can have a smaller largest-minimum
    angle. Reflex corners (a dart's tip, cut into the outline at ~350 deg) do not limit it: the
    material around them triangulates as well as anywhere."""
    worst = 180.0
    for p in pattern.panels:
        dense = [curves.dense_edge(*p.edge_endpoints(i), e, n) for i, e in enumerate(p.edges)]
        for i in range(len(dense)):
            t0, t1 = dense[i - 1][-1] - dense[i - 1][-2], dense[i][1] - dense[i][0]
            turn = float(np.degrees(np.arctan2(t0[0] * t1[1] - t0[1] * t1[0], t0 @ t1)))  # > 0: a left turn
            worst = min(worst, 180.0 - turn)
    return worst
