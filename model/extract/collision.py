"""The paper's post-fix after extraction: garment vertices that ended up inside the body are
pushed out along the body's normal, so a generated, edited or animated clothed body never shows
skin through its garment.

Inside is judged by the generalised winding number of the body mesh (robust to the small holes
and self-intersections of an extracted or posed body), the way out by the closest body point.
"""
from __future__ import annotations

import numpy as np


def _step(v: np.ndarray, bv: np.ndarray, bf: np.ndarray, margin: float) -> np.ndarray:
    """Mask (N,) of the vertices inside, after moving them (in place) to closest point + margin."""
    import igl

    w = igl.fast_winding_number(bv, bf, v)
    inside = np.abs(w) > 0.5
    if inside.any():
        _, face, closest = igl.point_mesh_squared_distance(v[inside], bv, bf)
        tri = bv[bf[face]]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        outward = np.sign(np.median(w[inside]))  # +1 for an outward-facing body, -1 for an inside-out one
        v[inside] = closest + outward * margin * n
    return inside


def push_out(garment_v: np.ndarray, body_v: np.ndarray, body_f: np.ndarray,
             margin: float = 0.003, rounds: int = 4) -> tuple[np.ndarray, int]:
    """(garment vertices (N, 3) with every vertex inside the body (V, 3) / (F, 3) moved to its
    closest body point plus `margin` m along that face's outward normal, how many moved).

    In a crease (under the chin, the groin, between the toes) `margin` out of one surface can be
    inside the next: such vertices are pushed again with half the margin, up to `rounds` times.
    The body's orientation is read from its winding numbers (an inside-out mesh, winding -1
    inside, works too). Empty inputs are returned as they are."""
    v = np.array(garment_v, np.float64)
    bv, bf = np.asarray(body_v, np.float64), np.asarray(body_f, np.int64)
    if not len(v) or not len(bf):
        return v, 0
    moved = _step(v, bv, bf, margin)
    todo = moved.copy()
    for k in range(1, rounds):
        if not todo.any():
            break
        sub = v[todo]
        again = _step(sub, bv, bf, margin / 2 ** k)
        v[todo] = sub
        todo[np.flatnonzero(todo)[~again]] = False
    return v, int(moved.sum())
