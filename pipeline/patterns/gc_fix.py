"""Bringing imported panels to our conventions without changing the garment they describe.

1. Facing (`normalise_facing`). GarmentCode decides a panel's right side from its placement: the
   normal after the 3-D rotation is compared with the direction from the body to the panel, and
   the edge loop is reversed if they disagree. Its files therefore hold clockwise outlines that
   face outwards (back panels with rotation 0). Our convention is counter-clockwise with the
   normal u x v pointing away from the body, so per frame-"body" panel:
   a. if u x v points towards its body part's axis (layout.part_axes), mirror the 2-D outline
      (u -> -u) and turn the placement 180 deg about v: every 3-D point stays where it was, the
      edge order (and so every stitch) is unchanged;
   b. if the outline is then clockwise (it faced the body as traced), reverse the loop (vertex and
      edge order, curve controls reversed) and remap the stitches that use it; a seam between a
      reversed and a kept edge flips its `reversed` flag so the same 3-D points still meet.
2. Sub-millimetre edges (`merge_tiny_edges`). An edge shorter than `min_length` is merged into a
   neighbour (the shared corner is dropped; the neighbour keeps its kind, controls and label),
   preferring an unsewn neighbour, else the longer one. A tiny edge sewn to another tiny edge
   loses that (sub-millimetre) seam first; one sewn to a long edge is kept for validation to
   report. Stitch references are remapped.
Both return the new pattern and a list of what they changed (strings naming panel and edge).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from core.rotations import matrix_to_rotvec, rotvec_to_matrix

from . import curves
from .layout import panel_parts, part_axes, placed_outline
from .model import EdgeRef, Panel, Pattern, Stitch
from .ops import reversed_loop

FLIP_V = np.diag([-1.0, 1.0, -1.0])  # 180 deg about the panel's v axis
FACING_TOL = 0.05
"""|cos| below which the placement does not tell the facing (the file's winding is kept)."""


def _mirrored(panel: Panel) -> Panel:
    s = np.array([-1.0, 1.0])
    edges = tuple(dataclasses.replace(e, controls=tuple(tuple(np.asarray(c) * s) for c in e.controls))
                  for e in panel.edges)
    R = rotvec_to_matrix(panel.placement.rotation) @ FLIP_V
    pl = dataclasses.replace(panel.placement, rotation=tuple(matrix_to_rotvec(R)))
    return dataclasses.replace(panel, vertices=tuple(tuple(np.asarray(v) * s) for v in panel.vertices),
                               edges=edges, placement=pl)


def _remap_stitches(stitches, maps: dict[str, list[int]], flipped: set[str]) -> tuple[Stitch, ...]:
    out = []
    for st in stitches:
        a = EdgeRef(st.a.panel, maps[st.a.panel][st.a.edge]) if st.a.panel in maps else st.a
        b = EdgeRef(st.b.panel, maps[st.b.panel][st.b.edge]) if st.b.panel in maps else st.b
        toggle = (st.a.panel in flipped) != (st.b.panel in flipped)
        out.append(Stitch(a, b, st.reversed != toggle))
    return tuple(out)


def normalise_facing(pattern: Pattern) -> tuple[Pattern, list[str]]:
    """Counter-clockwise outlines with u x v away from the body for every frame-"body" panel."""
    parts = panel_parts(pattern)
    axes = part_axes(pattern, parts)
    panels, maps, flipped, notes = [], {}, set(), []
    for p in pattern.panels:
        if p.placement.frame == "body":
            centre, d = axes[parts[p.name]]
            off = placed_outline(p).mean(0) - centre
            off -= (off @ d) * d
            normal = rotvec_to_matrix(p.placement.rotation)[:, 2]
            if np.linalg.norm(off) > 1e-3 and normal @ off < -FACING_TOL * np.linalg.norm(off):
                p = _mirrored(p)
                notes.append(f"panel '{p.name}': mirrored (its normal faced the body)")
            if curves.panel_area(p) < 0:
                v, e, m = reversed_loop(p.vertices, p.edges)
                p = dataclasses.replace(p, vertices=tuple(v), edges=tuple(e))
                maps[p.name], flipped = m, flipped | {p.name}
                notes.append(f"panel '{p.name}': edge loop reversed (clockwise seen from outside)")
        panels.append(p)
    if not notes:
        return pattern, []
    return dataclasses.replace(pattern, panels=tuple(panels),
                               stitches=_remap_stitches(pattern.stitches, maps, flipped)), notes


def _merge_one(panel: Panel, k: int, j: int) -> tuple[Panel, list[int]]:
    """Merge edge k into its neighbour j (k - 1 or k + 1 mod n): (panel, old -> new edge map)."""
    n = len(panel.edges)
    keep_at, gone = (j, k) if j == (k - 1) % n else (k, j)  # the merged edge starts where keep_at does
    drop_vertex = (keep_at + 1) % n
    verts = [v for i, v in enumerate(panel.vertices) if i != drop_vertex]
    edges = list(panel.edges)
    edges[keep_at] = panel.edges[j]
    del edges[gone]
    new = [i - (i > gone) for i in range(n)]
    new[gone] = new[keep_at]
    return dataclasses.replace(panel, vertices=tuple(verts), edges=tuple(edges)), new


def merge_tiny_edges(pattern: Pattern, min_length: float = 1e-3) -> tuple[Pattern, list[str]]:
    """Merge edges shorter than `min_length` (m) into neighbours (see the module docstring)."""
    notes, stitches, panels = [], list(pattern.stitches), {p.name: p for p in pattern.panels}
    changed = True
    while changed:
        changed = False
        sewn = {}
        for s, st in enumerate(stitches):
            sewn[(st.a.panel, st.a.edge)], sewn[(st.b.panel, st.b.edge)] = s, s
        for name, p in panels.items():
            L = curves.panel_edge_lengths(p)
            n = len(L)
            for k in np.flatnonzero(L < min_length):
                k = int(k)
                if n <= 3:
                    break
                if (name, k) in sewn:
                    st = stitches[sewn[(name, k)]]
                    other = st.b if (st.a.panel, st.a.edge) == (name, k) else st.a
                    if curves.panel_edge_lengths(panels[other.panel])[other.edge] >= min_length:
                        continue  # sewn to a real edge: validation reports it
                    del stitches[sewn[(name, k)]]
                    notes.append(f"panel '{name}' edge {k}: dropped its {1000 * L[k]:.2f} mm seam to panel "
                                 f"'{other.panel}' edge {other.edge}")
                    changed = True
                    break
                prev, nxt = (k - 1) % n, (k + 1) % n
                j = min((prev, nxt), key=lambda i: ((name, i) in sewn, -L[i]))
                panels[name], m = _merge_one(p, k, j)
                stitches = list(_remap_stitches(stitches, {name: m}, set()))
                notes.append(f"panel '{name}' edge {k}: {1000 * L[k]:.2f} mm edge merged into edge {j}")
                changed = True
                break
            if changed:
                break
    if not notes:
        return pattern, []
    return dataclasses.replace(pattern, panels=tuple(panels[p.name] for p in pattern.panels),
                               stitches=tuple(stitches)), notes
