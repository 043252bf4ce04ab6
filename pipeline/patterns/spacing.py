"""Where the box mesh puts each panel edge's vertices: arc-length fractions, equal across stitches,
graded next to corners where a fine and a coarse edge meet.

Uniform spacing (n = ceil(L / h) segments of one edge, the longer edge's n on both sides of a
stitch) suits edges that are long next to h. An edge much shorter than h is one segment: where it
meets a neighbour spaced at h, the corner joins a 1 mm segment to a 15 mm one and every triangle
there is a sliver that no interior point can mend (boundary points are fixed: stitches share them).
GarmentCode leaves such edges at a dart's mouth (1.2-1.3 mm, sewn to the bodice's equally short
edge; 4.4 deg triangles at h = 15 mm in spec_js_mean_all_specification.json). So:
 1. every edge starts uniform;
 2. at a corner whose two segments differ by more than JUMP x, the coarser edge's size at that end
    drops to GRADE x the finer one's, and along the edge the size grows back towards h by at most
    GRADE per segment: size(x) = min(h, s0 + ln(GRADE) x, s1 + ln(GRADE) (L - x)), x the arc length
    from the start, vertices equidistributed in the integral of 1 / size;
 3. both edges of a stitch share one set of fractions (mirrored, t -> 1 - t, for a reversed seam),
    so vertex k pairs with vertex k (or n - k) and a gather is spread evenly along both edges;
 4. 2-3 repeat until no corner jumps (grading an edge grades its partner, which can make a new
    jump on the partner's panel).
Edges nobody grades keep exactly the uniform spacing: outlines without such corners (every panel
of our programs, whose shortest edges are ~3 cm) mesh exactly as before. A convex sharp corner
needs nothing here: uniform spacing already triangulates a narrow wedge at about its tip angle;
reflex dart tips are harmless.
"""
from __future__ import annotations

import numpy as np

from . import curves
from .model import Pattern

JUMP = 2.0
"""A corner whose neighbouring segments differ by more than this factor is graded (a 2:1 corner
still triangulates above 25 deg)."""
GRADE = 1.5
"""Largest ratio of consecutive segments along a graded edge."""
SAMPLES = 8192
"""Intervals of the numeric integral of 1 / size per graded edge."""

Key = tuple[str, int]


def graded_fractions(length: float, s0: float, s1: float, h: float, grade: float = GRADE) -> np.ndarray:
    """Arc-length fractions (n + 1,), 0 to 1, of an edge of `length` (m) whose segment size is s0
    at its start and s1 at its end and grows by `grade` per segment up to h (module docstring,
    step 2); n = ceil of the integral of 1 / size, so s0 = s1 = h gives n = ceil(length / h)."""
    a = np.log(grade)
    x = np.linspace(0.0, length, SAMPLES + 1)
    size = np.minimum(np.minimum(s0 + a * x, s1 + a * (length - x)), h)
    inv = 1.0 / size
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(x))])
    n = max(1, int(np.ceil(phi[-1] - 1e-9)))
    t = np.interp(np.linspace(0.0, phi[-1], n + 1), phi, x) / length
    t[0], t[-1] = 0.0, 1.0
    return t


class BoundarySpacing:
    """Arc-length fractions of every (panel, edge)'s box-mesh vertices (module docstring).

    pattern: a valid pattern (stitched edges exist, none sewn twice); h: target edge length (m)."""

    def __init__(self, pattern: Pattern, h: float, jump: float = JUMP, grade: float = GRADE):
        self.h, self.grade = float(h), float(grade)
        self.lengths = {(p.name, i): float(L)
                        for p in pattern.panels for i, L in enumerate(curves.panel_edge_lengths(p))}
        # a group is one edge or a stitched pair: members (key, flipped), the reference (longer) length,
        # its end sizes in the reference orientation, fractions, and whether it is still uniform
        self.group_of: dict[Key, tuple[int, bool]] = {}
        self.groups: list[dict] = []
        for st in pattern.stitches:
            self._add_group([((st.a.panel, st.a.edge), False), ((st.b.panel, st.b.edge), st.reversed)])
        for key in self.lengths:
            if key not in self.group_of:
                self._add_group([(key, False)])
        corners = [((p.name, (c - 1) % len(p.edges)), (p.name, c)) for p in pattern.panels for c in range(len(p.edges))]
        for _ in range(100):  # each pass lowers sizes by >= jump / grade: few passes
            if not self._grade_corners(corners, jump):
                break

    def _add_group(self, members: list[tuple[Key, bool]]) -> None:
        L = max(self.lengths[k] for k, _ in members)
        n = max(1, int(np.ceil(L / self.h - 1e-9)))
        g = {"members": members, "length": L, "sizes": [self.h, self.h], "t": np.linspace(0.0, 1.0, n + 1),
             "uniform": True}
        for k, flipped in members:
            self.group_of[k] = (len(self.groups), flipped)
        self.groups.append(g)

    def fractions(self, key: Key) -> np.ndarray:
        """Arc-length fractions (n + 1,) from the edge's start (0) to its end (1)."""
        gi, flipped = self.group_of[key]
        t = self.groups[gi]["t"]
        return 1.0 - t[::-1] if flipped else t

    def count(self, key: Key) -> int:
        """Segments of the edge (the same on both sides of a stitch)."""
        return len(self.groups[self.group_of[key][0]]["t"]) - 1

    def uniform(self, key: Key) -> bool:
        """True while the edge is spaced evenly (curves.resample_edge with `count` segments)."""
        return self.groups[self.group_of[key][0]]["uniform"]

    def _end_segment(self, key: Key, end: int) -> float:
        t = self.fractions(key)
        return self.lengths[key] * float(t[1] - t[0] if end == 0 else t[-1] - t[-2])

    def _grade_corners(self, corners, jump: float) -> bool:
        """Step 2 at every corner (edge a ends where edge b starts); True if any size dropped."""
        changed = set()
        for a, b in corners:
            sa, sb = self._end_segment(a, 1), self._end_segment(b, 0)
            if max(sa, sb) <= jump * min(sa, sb):
                continue
            key, end, fine = (a, 1, sb) if sa > sb else (b, 0, sa)
            gi, flipped = self.group_of[key]
            g = self.groups[gi]
            j = end if not flipped else 1 - end
            # size(0) = s0 makes a first segment of ~s0 (grade - 1) / ln(grade): aim it at grade x fine
            target = self.grade * fine * np.log(self.grade) / (self.grade - 1.0) * g["length"] / self.lengths[key]
            if target < g["sizes"][j]:
                g["sizes"][j] = target
                changed.add(gi)
        for gi in changed:
            g = self.groups[gi]
            g["t"], g["uniform"] = graded_fractions(g["length"], *g["sizes"], self.h, self.grade), False
        return bool(changed)

    def refine(self, key: Key) -> None:
        """Halve every segment of the edge and of its stitch partner (a segment Delaunay missed)."""
        g = self.groups[self.group_of[key][0]]
        t = g["t"]
        if g["uniform"]:
            g["t"] = np.linspace(0.0, 1.0, 2 * (len(t) - 1) + 1)
            return
        out = np.empty(2 * len(t) - 1)
        out[::2], out[1::2] = t, 0.5 * (t[:-1] + t[1:])
        g["t"] = out
