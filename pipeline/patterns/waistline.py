"""The waistline of imported lower garments: the edges the cloth simulator pins to the skin.

The simulator pins the box-mesh vertices of edges labelled "waist" or "waistband" while a garment
settles and keeps them attached afterwards (pipeline.sim PinConfig.labels / hold_labels): that is
what holds a skirt or trousers up. Our programs label those edges; imported GarmentCode files
mostly do not (the 2021 templates label nothing, specification files only "lower_interface", the
bodice-to-skirt seam), so their skirts and trousers slid down to the ankles.

`label_waistline` labels them on a pattern already on our body (gc_frame.map_onto_body) when
1. no edge is labelled "waist" or "waistband" yet (ours, and files that say so, stay as they are);
2. it is a lower garment: no panel reaches LOWER_TOP of the way from the waist up to the neck base
   (tops, dresses and jumpsuits reach the shoulders; a lower garment's top is mapped to the waist);
3. and then only the edges at its top: the unsewn edges form the sewn garment's boundary loops
   (waist, hem, leg openings; `boundary_loops` walks them corner to corner across the seams); in
   the loop that reaches highest, the edges reaching within WAIST_DROP of its top that are not
   steep (a free dart leg or a placket's side runs down from the waist; a waistband's short ends
   are vertical). On a waistband panel (named wb_*, *waistband*, band_*, or labelled waistband)
   the label is "waistband", as our programs label a band's top edge; elsewhere "waist".
Heights are those of the rigidly placed panels (layout.placed_outline: metres, Z up).
"""
from __future__ import annotations

import dataclasses
import re
from typing import Mapping

import numpy as np

from .frames import complete_landmarks
from .layout import edge_points_3d, placed_outline
from .model import Pattern

PINNED_LABELS = ("waist", "waistband")
"""Labels the simulator pins (pipeline.sim PinConfig defaults)."""
LOWER_TOP = 0.5
"""A garment whose top stays below waist + LOWER_TOP (neck base - waist) is a lower one: under the
bust, well above any skirt's or trousers' waist, well below any top's shoulders."""
WAIST_DROP = 0.08
"""An edge of the top loop whose highest point is within this many metres of the loop's top is at
the waist (GarmentCode trousers' back rise is a few cm above the front)."""
STEEP = 0.7
"""A chord with |dz| >= STEEP x its length runs down from the waist, not around it."""
_BAND_NAME = re.compile(r"(^|[^a-z])(wb|band)([^a-z]|$)|waistband")

Key = tuple[str, int]


def free_edges(pattern: Pattern) -> list[Key]:
    """(panel, edge) of every unsewn edge, in panel and edge order."""
    sewn = {(s.panel, s.edge) for st in pattern.stitches for s in (st.a, st.b)}
    return [(p.name, i) for p in pattern.panels for i in range(len(p.edges)) if (p.name, i) not in sewn]


def boundary_loops(pattern: Pattern) -> list[list[Key]]:
    """The free edges grouped into the boundary loops of the sewn garment, each in walking order.

    From the end of a free edge, the next one is found by turning about that corner: the panel's
    other edge at the corner if it is free, else across its seam to the corresponding corner of
    the partner edge (its start or end, by the seam's orientation) and on from there."""
    partner = {}
    for st in pattern.stitches:
        partner[(st.a.panel, st.a.edge)] = (st.b.panel, st.b.edge, st.reversed)
        partner[(st.b.panel, st.b.edge)] = (st.a.panel, st.a.edge, st.reversed)
    n_edges = {p.name: len(p.edges) for p in pattern.panels}
    free = set(free_edges(pattern))

    def step(panel: str, corner: int, came: int) -> tuple[str, int, int] | None:
        """The free edge after arriving at `corner` of `panel` along edge `came`, and its far corner."""
        for _ in range(4 * sum(n_edges.values())):  # a corner joins finitely many seams
            n = n_edges[panel]
            other = corner if came == (corner - 1) % n else (corner - 1) % n
            if (panel, other) in free:
                return panel, other, (other + 1) % n if other == corner else other
            q, k, rev = partner[(panel, other)]
            at_start = other == corner  # the corner is the start of `other`
            panel, came = q, k
            corner = k if at_start != rev else (k + 1) % n_edges[q]  # reversed seams join start to end
        return None

    loops, seen = [], set()
    for start in free_edges(pattern):
        if start in seen:
            continue
        loop, (panel, edge), corner = [], start, (start[1] + 1) % n_edges[start[0]]
        while (panel, edge) not in seen:
            seen.add((panel, edge))
            loop.append((panel, edge))
            nxt = step(panel, corner, edge)
            if nxt is None:  # a corner that closes no fan (a non-manifold seam): end the loop here
                break
            panel, edge, corner = nxt
        loops.append(loop)
    return loops


def is_lower_garment(pattern: Pattern, landmarks: Mapping) -> bool:
    """True if no panel reaches LOWER_TOP of the way from the waist to the neck base."""
    lm = complete_landmarks(landmarks)
    top = max(float(placed_outline(p, lm)[:, 2].max()) for p in pattern.panels)
    waist, neck = float(lm["waist"][2]), float(lm["neck_base"][2])
    return top < waist + LOWER_TOP * (neck - waist)


def _is_band(panel) -> bool:
    return panel.label == "waistband" or bool(_BAND_NAME.search(panel.name.lower()))


def waist_edges(pattern: Pattern, landmarks: Mapping) -> list[Key]:
    """The top loop's edges at the waist (module docstring, step 3), in walking order."""
    lm = complete_landmarks(landmarks)
    pts = {k: edge_points_3d(pattern.panel(k[0]), k[1], lm) for k in free_edges(pattern)}
    loops = boundary_loops(pattern)
    if not loops:
        return []
    top_loop = max(loops, key=lambda loop: max(float(pts[k][:, 2].max()) for k in loop))
    top = max(float(pts[k][:, 2].max()) for k in top_loop)
    out = []
    for k in top_loop:
        e = pts[k]
        chord = e[-1] - e[0]
        steep = abs(chord[2]) >= STEEP * max(float(np.linalg.norm(chord)), 1e-12)
        if e[:, 2].max() >= top - WAIST_DROP and not steep:
            out.append(k)
    return out


def label_waistline(pattern: Pattern, landmarks: Mapping) -> tuple[Pattern, list[tuple[str, int, str]]]:
    """`pattern` with its waist edges labelled (module docstring) and the (panel, edge, label) it
    labelled, each also noted in meta["import_fixes"]; unchanged, with [], where it has pinned
    labels already or is no lower garment."""
    if any(e.label in PINNED_LABELS for p in pattern.panels for e in p.edges):
        return pattern, []
    if not is_lower_garment(pattern, landmarks):
        return pattern, []
    panels, done, notes = {p.name: p for p in pattern.panels}, [], []
    for name, i in waist_edges(pattern, landmarks):
        p = panels[name]
        label = "waistband" if _is_band(p) else "waist"
        old = p.edges[i].label
        edges = list(p.edges)
        edges[i] = dataclasses.replace(edges[i], label=label)
        panels[name] = dataclasses.replace(p, edges=tuple(edges))
        done.append((name, i, label))
        notes.append(f"panel '{name}' edge {i}: labelled '{label}'" + (f" (was '{old}')" if old else "")
                     + ", the top of a lower garment (pinned to the body)")
    if not done:
        return pattern, []
    meta = {**pattern.meta, "import_fixes": [*pattern.meta.get("import_fixes", ()), *notes]}
    return dataclasses.replace(pattern, panels=tuple(panels[p.name] for p in pattern.panels), meta=meta), done
