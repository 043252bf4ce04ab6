"""Operations on panels: mirror a panel to the body's other side, reverse an edge loop."""
from __future__ import annotations

import dataclasses

import numpy as np

from core.rotations import matrix_to_rotvec, rotvec_to_matrix

from .frames import mirror_name
from .model import Edge, Panel, Placement

MIRROR = np.diag([-1.0, 1.0, 1.0])


def mirror_placement(pl: Placement) -> Placement:
    """Placement of the X-mirrored panel (whose outline is mirrored u -> -u): frame and anchor swap
    sides, translation x flips, rotation R -> S R S with S = diag(-1, 1, 1) (see frames.py)."""
    R = MIRROR @ rotvec_to_matrix(pl.rotation) @ MIRROR
    wrap = pl.wrap
    if wrap is not None and wrap.apex is not None:
        wrap = dataclasses.replace(wrap, apex=(-wrap.apex[0], wrap.apex[1]))
    return Placement(frame=mirror_name(pl.frame), anchor=mirror_name(pl.anchor),
                     rotation=tuple(matrix_to_rotvec(R)),
                     translation=(-pl.translation[0], pl.translation[1], pl.translation[2]), wrap=wrap)


def reversed_loop(vertices, edges, flip_x: bool = False) -> tuple[list, list[Edge], list[int]]:
    """Trace a loop the other way round (optionally mirroring x first): new vertices, new edges and
    the map old edge index -> new edge index (old edge i becomes new edge n-1-i)."""
    n = len(vertices)
    s = np.array([-1.0 if flip_x else 1.0, 1.0])
    m = [tuple(np.asarray(v) * s) for v in vertices]
    new_v = [m[(n - j) % n] for j in range(n)]
    new_e = []
    for j in range(n):
        e = edges[n - 1 - j]
        ctrl = [tuple(np.asarray(c) * s) for c in e.controls][::-1]
        new_e.append(Edge(kind=e.kind, controls=tuple(ctrl), label=e.label))
    return new_v, new_e, [n - 1 - i for i in range(n)]


def mirror_panel(panel: Panel, name: str | None = None) -> tuple[Panel, list[int]]:
    """The panel's mirror image on the body's other side (still counter-clockwise seen from
    outside) and the map old edge index -> new edge index."""
    v, e, idx = reversed_loop(panel.vertices, panel.edges, flip_x=True)
    return Panel(name=name or mirror_name(panel.name), vertices=tuple(v), edges=tuple(e),
                 placement=mirror_placement(panel.placement), label=panel.label), idx
