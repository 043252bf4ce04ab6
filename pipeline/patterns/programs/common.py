"""Drafting helpers shared by the garment programs: an outline builder, body proportions derived
from the eight measurements, standard placements, and stitch bookkeeping.

Panel coordinates: u to the right and v up as seen from outside the garment; outlines are
traced counter-clockwise, so the normal points away from the body (DESIGN.md frames).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from core.rotations import basis_rotvec as _basis_rotvec

from .. import curves
from ..model import Edge, EdgeRef, Panel, Placement, Stitch, Wrap

EX, EY, EZ = np.eye(3)


def basis_rotvec(u, v) -> tuple[float, float, float]:
    """A panel placement's rotation (axis-angle, as Placement stores it) taking the panel's axes
    to (u, v, u x v)."""
    return tuple(float(x) for x in _basis_rotvec(u, v))


FRONT_ROT = basis_rotvec(EX, EZ)    # u -> left (+x), v -> up, normal -> forward (-y)
BACK_ROT = basis_rotvec(-EX, EZ)    # seen from behind: u -> the body's right, normal -> backward
SLEEVE_ROT = basis_rotvec(EY, EZ)   # in frame arm_l: u -> backward, v -> towards the shoulder, normal -> outer side
TORSO_WRAP = Wrap(kind="revolve", max_angle=2.5)
# A straight skirt closes around the hips at its rest size: each panel may span half the ring,
# wrapped 7 mm off the body (the cloth's offset), so the side seams start close together.
HIP_WRAP = Wrap(kind="revolve", max_angle=np.pi, clearance=0.007)
# Sleeves likewise: wrapped 2 cm off a thin arm, a sleeve's underarm seam stayed 8 cm open after sewing.
LIMB_WRAP = Wrap(kind="revolve", max_angle=0.92 * 2 * np.pi, clearance=0.007)


class Outline:
    """Builds a closed outline edge by edge; each add returns the new edge's index."""

    def __init__(self, start):
        self.vertices = [tuple(map(float, start))]
        self.edges: list[Edge] = []

    def _add(self, end, edge: Edge) -> int:
        self.edges.append(edge)
        self.vertices.append(tuple(map(float, end)))
        return len(self.edges) - 1

    def line(self, end, label: str = "") -> int:
        return self._add(end, Edge("line", (), label))

    def quad(self, ctrl, end, label: str = "") -> int:
        return self._add(end, Edge("quadratic", (tuple(ctrl),), label))

    def cubic(self, c1, c2, end, label: str = "") -> int:
        return self._add(end, Edge("cubic", (tuple(c1), tuple(c2)), label))

    def arc(self, mid, end, label: str = "") -> int:
        return self._add(end, Edge("arc", (tuple(mid),), label))

    def close_line(self, label: str = "") -> int:
        """Close with a straight edge back to the start."""
        return self._add(self.vertices[0], Edge("line", (), label))

    def close_arc(self, mid, label: str = "") -> int:
        return self._add(self.vertices[0], Edge("arc", (tuple(mid),), label))

    def panel(self, name: str, placement: Placement, label: str = "") -> Panel:
        if np.allclose(self.vertices[-1], self.vertices[0]):
            verts = self.vertices[:-1]
        else:
            raise ValueError(f"outline of {name} is not closed")
        return Panel(name=name, vertices=tuple(verts), edges=tuple(self.edges), placement=placement, label=label)


CLOTH_OFFSET = 0.007
"""Distance (m) at which simulated cloth rests from the skin (the simulator's particle radius 3 mm
plus its contact margin 4 mm): a ring of cloth around a body part of girth g is 2 pi CLOTH_OFFSET
longer than g when it just touches, so every fitted opening adds that before its ease."""


def leg_wrap(crotch_depth: float) -> Wrap:
    """Wrap of a trouser panel whose crotch point lies `crotch_depth` (m) below its waist: around
    the pelvis down to the crotch curve's start, around its leg below the crotch, 7 mm off the body
    (the cloth's offset) like a straight skirt, so the panels start at their rest size."""
    return Wrap(kind="revolve", max_angle=np.pi, clearance=CLOTH_OFFSET, crotch=(-0.5 * crotch_depth, -crotch_depth))


def worn(girth: float) -> float:
    """Length (m) of a cloth ring that just touches a body part of `girth` (m)."""
    return float(girth) + 2 * np.pi * CLOTH_OFFSET


@dataclass(frozen=True)
class Body:
    """Body proportions for drafting (metres), from the measurement dict. Girths are full
    circumferences; depths are measured down from the neck point (top of the shoulder seam)."""

    m: Mapping[str, float]

    @property
    def height(self):
        return self.m["height"]

    def __getattr__(self, k):
        try:
            return self.m[k]
        except KeyError:
            raise AttributeError(k) from None

    # the neckline sits at the neck base; without a measured one, 1.25x the narrowest neck girth
    # (Anny's extreme bodies: 1.13-1.40x, most on women)
    neck_base = property(lambda s: s.m.get("neck_base", 1.25 * s.m["neck"]))
    neck_half = property(lambda s: worn(s.neck_base) / (2 * np.pi))  # first guess; programs fit it
    shoulder_x = property(lambda s: 0.47 * s.m["shoulder_width"])  # seam end, a little inside the breadth
    shoulder_drop = property(lambda s: 0.36 * (s.shoulder_x - s.neck_half))   # ~20 deg slope
    armhole_depth = property(lambda s: 0.125 * s.height)
    waist_depth = property(lambda s: 0.235 * s.height)
    hip_depth = property(lambda s: 0.11 * s.height)                           # waist to hip line
    waist_height = property(lambda s: s.m.get("waist_height", 0.61 * s.height))   # above the floor
    # waist to crotch plus 1.5 cm of ease; an estimated waist height gets a floor of 18 cm
    crotch_depth = property(lambda s: max(0.08 if "waist_height" in s.m else 0.18,
                                          s.waist_height - s.m["inseam"]) + 0.015)
    # total rise, waist to waist under the crotch; None where unmeasured (trousers then keep their
    # drafted crotch extension)
    crotch_length = property(lambda s: s.m.get("crotch_length"))
    bicep = property(lambda s: 0.34 * s.m["chest"])
    arm_root = property(lambda s: s.m.get("arm_root", s.bicep))   # the arm where a sleeve is set in
    wrist = property(lambda s: 0.175 * s.m["chest"])
    thigh = property(lambda s: 0.6 * s.m["hips"])
    ankle = property(lambda s: 0.25 * s.m["hips"])
    torso_depth = property(lambda s: 1.15 * s.m["chest"] / (2 * np.pi))       # flat panel offset
    hip_depth_offset = property(lambda s: 1.15 * s.m["hips"] / (2 * np.pi))

    def torso_girth(self, depth: float) -> float:
        """Body girth at `depth` below the neck point: chest above the underarm, then waist, hips."""
        d = [self.armhole_depth, self.waist_depth, self.waist_depth + self.hip_depth]
        g = [self.m["chest"], self.m["waist"], self.m["hips"]]
        return float(np.interp(depth, d, g))

    def arm_girth(self, s: float) -> float:
        """Arm girth at distance s from the shoulder point along the arm."""
        return float(np.interp(s, [0.2 * self.arm_length, self.arm_length], [self.bicep, self.wrist]))

    def leg_girth(self, s: float) -> float:
        """Leg girth at distance s below the crotch."""
        return float(np.interp(s, [0.0, self.inseam], [self.thigh, self.ankle]))


def placement(frame: str, anchor: str, rot, t, wrap: Wrap | None) -> Placement:
    return Placement(frame=frame, anchor=anchor, rotation=tuple(rot), translation=tuple(map(float, t)), wrap=wrap)


class Stitches:
    """Collects stitches as (panel, edge) pairs, reversed (the usual seam) unless told."""

    def __init__(self):
        self.items: list[Stitch] = []

    def add(self, pa: str, ea: int, pb: str, eb: int, reversed: bool = True) -> None:
        self.items.append(Stitch(EdgeRef(pa, int(ea)), EdgeRef(pb, int(eb)), reversed))


def remap(idx: dict, m: list[int]) -> dict:
    """Apply an old -> new edge index map (from mirror_panel) to an edge-index dict."""
    return {k: (m[v] if isinstance(v, int) else [m[x] for x in v]) for k, v in idx.items()}


def edge_len(panel: Panel, i: int) -> float:
    return curves.edge_length(*panel.edge_endpoints(i), panel.edges[i])


def solve_monotone(f, target: float, lo: float, hi: float, iters: int = 60) -> float:
    """x in [lo, hi] with f(x) = target for increasing f (bisection; clamps at the ends)."""
    if f(lo) >= target:
        return lo
    if f(hi) <= target:
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


def band_panel(name: str, bottom_lengths: list[float], height: float, pl: Placement,
               label: str = "waistband") -> tuple[Panel, dict[str, list[int] | int]]:
    """A straight strip (waistband, cuff): bottom edge split into `bottom_lengths` (left to right),
    top edge, two short sides. Returns the panel and edge indices {"bottom": [...], "top", "side+",
    "side-"}."""
    total = float(sum(bottom_lengths))
    o = Outline((-total / 2, 0.0))
    x, bottom = -total / 2, []
    for L in bottom_lengths:
        x += L
        bottom.append(o.line((x, 0.0), "seam"))
    side_p = o.line((total / 2, height), "side")
    top = o.line((-total / 2, height), label)
    side_m = o.close_line("side")
    return o.panel(name, pl, label), {"bottom": bottom, "top": top, "side+": side_p, "side-": side_m}
