"""Plane cross-sections of a closed triangle mesh, for girth measurements (numpy, vectorised)."""
from __future__ import annotations

import numpy as np

from core.mesh import graph_components


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes for a plane normal (3,); for +Z: (+X, +Y)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = helper - (helper @ n) * n
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u)])


def section(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray,
            normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The intersection of a mesh with a plane, as points and the loop each belongs to.

    Args:
        vertices (V, 3), faces (F, 3); origin (3,) a point of the plane, normal (3,).
    Returns:
        points (M, 3) where mesh edges cross the plane, and loop labels (M,) (one per closed
        cross-section curve; on a closed mesh each curve is a closed loop).
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    # 1. Signed distances; nudge exact zeros so that every crossing is a proper edge crossing.
    d = (v - origin) @ (np.asarray(normal, float) / np.linalg.norm(normal))
    d[d == 0.0] = 1e-12
    above = d[f] > 0
    crossing = above.any(1) & ~above.all(1)
    if not crossing.any():
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    fc = f[crossing]
    # 2. The two crossed edges of each crossing triangle (edge k joins corners k and k+1).
    ends = np.stack([fc, np.roll(fc, -1, axis=1)], -1)  # (Fc, 3, 2)
    crossed = (d[ends[..., 0]] > 0) != (d[ends[..., 1]] > 0)  # (Fc, 3), two True per row
    edges = np.sort(ends[crossed].reshape(-1, 2, 2), axis=-1)  # (Fc, 2 edges, 2 vertices)
    # 3. One node per crossed mesh edge, shared by the two triangles around it.
    uniq, node = np.unique(edges.reshape(-1, 2), axis=0, return_inverse=True)
    a, b = uniq[:, 0], uniq[:, 1]
    t = d[a] / (d[a] - d[b])
    points = v[a] + t[:, None] * (v[b] - v[a])
    # 4. Loops = connected components of the segment graph.
    return points, graph_components(node.reshape(-1, 2), len(uniq))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of the cross product of 2-D vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices (H, 2) of the convex hull of 2-D points (N, 2), counter-clockwise (monotone
    chain; collinear points dropped)."""
    pts = np.unique(np.asarray(points, float), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        chain: list[np.ndarray] = []
        for p in seq:
            while len(chain) >= 2 and _cross(chain[-1] - chain[-2], p - chain[-2]) <= 0:
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def perimeter(polygon: np.ndarray) -> float:
    """Perimeter of a closed polygon (H, 2)."""
    return float(np.linalg.norm(polygon - np.roll(polygon, 1, axis=0), axis=1).sum())


def inside_convex(hull: np.ndarray, point: np.ndarray) -> bool:
    """Whether a 2-D point (2,) lies inside a counter-clockwise convex polygon (H, 2)."""
    if len(hull) < 3:
        return False
    edge = np.roll(hull, -1, axis=0) - hull
    return bool((_cross(edge, point - hull) >= 0).all())


def enclosing_loop(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray,
                   normal: np.ndarray) -> np.ndarray | None:
    """The 2-D convex hull (H, 2), in plane_basis(normal) coordinates about ``origin``, of the
    cross-section loop that encloses ``origin`` (e.g. the torso, not the arms); None if no loop
    does. If loops are nested (the mouth cavity inside the neck), the outermost is taken."""
    points, labels = section(vertices, faces, origin, normal)
    if len(points) == 0:
        return None
    flat = (points - origin) @ plane_basis(normal).T
    best = None
    for k in range(labels.max() + 1):
        hull = convex_hull_2d(flat[labels == k])
        if inside_convex(hull, np.zeros(2)) and (best is None or perimeter(hull) > perimeter(best)):
            best = hull
    return best


def girth(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray,
          normal: np.ndarray) -> float:
    """Tape-measure girth (m): perimeter of the convex hull of the loop enclosing ``origin``
    (NaN if none)."""
    hull = enclosing_loop(vertices, faces, origin, normal)
    return float("nan") if hull is None else perimeter(hull)
