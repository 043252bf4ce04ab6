"""Our own quality triangulation of a panel outline (no Triangle/meshpy: their licence forbids
commercial use).

Method, for a closed boundary polyline already resampled at spacing ~h:
 1. fill the interior with a hexagonal (equilateral) lattice of spacing h, keeping points at
    least `clearance * h` inside the boundary;
 2. Delaunay-triangulate boundary + interior points (scipy) and drop triangles whose centroid
    lies outside the polygon;
 3. check that every boundary segment is a triangle edge (the boundary is dense enough that
    Delaunay respects it); a missing segment is repaired by deleting interior points that
    encroach on its diametral circle, and reported if boundary points themselves encroach;
 4. a few rounds of smoothing of the interior points (each moved to the area-weighted mean of
    its triangles' circumcentres, optimal-Delaunay style) on the fixed connectivity, then one
    re-triangulation (Delaunay flips whatever the moves made non-Delaunay);
 5. Delaunay refinement of any triangle still below the minimum angle (circumcentre insertion,
    as in Ruppert's algorithm but never splitting the boundary, whose points stitches share);
    where the boundary is graded far below h (spacing.py: a tiny edge), later rounds space the
    insertions by the triangles' own size and fall back to centroids (_insertion_points).
Boundary points (the first M output points) never move, so stitched edges keep their vertices.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from .model import PatternError

_CHUNK = 1 << 21  # pairwise work per numpy chunk (points x segments)


class TriangulationError(PatternError):
    """The boundary was too coarse somewhere: `segments` lists the boundary segment indices
    (segment i joins boundary points i and i+1) Delaunay could not recover."""

    def __init__(self, message: str, segments: np.ndarray):
        super().__init__(message)
        self.segments = np.asarray(segments, int)


@dataclass(frozen=True, kw_only=True)
class TriangulationConfig:
    """Settings of `triangulate_polygon`."""

    clearance: float = 0.6
    """Interior lattice points keep at least clearance * h from the boundary (0.5 - 0.7 is good)."""
    smoothing_iterations: int = 4
    """Rounds of interior smoothing (0 = raw lattice, the naive baseline)."""
    min_angle: float = 20.5
    """Triangles with a smaller angle (deg) get their circumcentre inserted (Delaunay refinement;
    0 = off)."""


def points_in_polygon(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points p (N, 2) against a closed polygon (M, 2): bool (N,)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    out = np.zeros(len(p), bool)
    step = max(1, _CHUNK // len(poly))
    dy = np.where(b[:, 1] == a[:, 1], 1e-300, b[:, 1] - a[:, 1])
    for s in range(0, len(p), step):
        px, py = p[s:s + step, 0:1], p[s:s + step, 1:2]
        straddle = (a[:, 1] > py) != (b[:, 1] > py)
        x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / dy
        out[s:s + step] = (np.count_nonzero(straddle & (px < x_cross), axis=1) % 2) == 1
    return out


def distance_to_polyline(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Exact distance from points p (N, 2) to the closed polyline poly (M, 2): (N,)."""
    a, ab = poly, np.roll(poly, -1, axis=0) - poly
    ab2 = np.maximum((ab ** 2).sum(1), 1e-30)
    out = np.empty(len(p))
    step = max(1, _CHUNK // len(poly))
    for s in range(0, len(p), step):
        ap = p[s:s + step, None, :] - a[None]
        t = np.clip((ap * ab).sum(-1) / ab2, 0.0, 1.0)
        out[s:s + step] = np.sqrt(((ap - t[..., None] * ab) ** 2).sum(-1).min(1))
    return out


class BoundaryDistance:
    """Fast approximate distance to a closed polyline: a k-d tree over the polyline resampled at
    spacing <= h/4 (overestimates the true distance at 0.6 h by under 2% of h)."""

    def __init__(self, poly: np.ndarray, h: float):
        seg = np.roll(poly, -1, axis=0) - poly
        n = np.maximum(np.ceil(np.linalg.norm(seg, axis=1) / (h / 4)).astype(int), 1)
        t = np.concatenate([np.arange(k) / k for k in n])
        self.tree = cKDTree(np.repeat(poly, n, axis=0) + t[:, None] * np.repeat(seg, n, axis=0))

    def __call__(self, p: np.ndarray) -> np.ndarray:
        return self.tree.query(p)[0]


def hex_lattice(lo: np.ndarray, hi: np.ndarray, h: float) -> np.ndarray:
    """Equilateral lattice points of spacing h covering the box [lo, hi]: (K, 2)."""
    dy = h * np.sqrt(3) / 2
    ys = np.arange(lo[1], hi[1] + dy, dy)
    xs = np.arange(lo[0] - h, hi[0] + h, h)
    X = xs[None, :] + (np.arange(len(ys)) % 2)[:, None] * (h / 2)
    return np.stack([X.ravel(), np.repeat(ys, len(xs))], axis=1)


def triangle_angles(p: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Interior angles in degrees of each triangle: (T, 3)."""
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    def ang(u, v):
        cos = (u * v).sum(1) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300)
        return np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return np.stack([ang(b - a, c - a), ang(a - b, c - b), ang(a - c, b - c)], axis=1)


def triangle_areas(p: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Signed areas (T,) of 2-D triangles (positive counter-clockwise)."""
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    return 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])


def _delaunay_inside(pts: np.ndarray, m: int, boundary: np.ndarray) -> np.ndarray:
    """Delaunay triangles of pts inside the boundary (its first m points), counter-clockwise.

    With every boundary segment recovered, a triangle with an interior vertex lies inside, so
    only all-boundary triangles need the point-in-polygon test; zero-area triangles (Qhull's
    triangulated collinear hull points) are dropped."""
    tris = Delaunay(pts).simplices
    area = triangle_areas(pts, tris)
    scale = np.abs(area).max() if len(area) else 1.0
    tris, area = tris[np.abs(area) > 1e-9 * scale], area[np.abs(area) > 1e-9 * scale]
    on_b = (tris < m).all(axis=1)
    keep = ~on_b
    keep[on_b] = points_in_polygon(pts[tris[on_b]].mean(axis=1), boundary)
    tris, area = tris[keep], area[keep]
    tris[area < 0] = tris[area < 0][:, [0, 2, 1]]
    return tris


def _missing_segments(tris: np.ndarray, m: int, n: int) -> np.ndarray:
    """Boundary segments i -> i+1 (mod m) that are not an edge of any triangle."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    keys = np.sort(e, axis=1) @ np.array([n, 1])
    i = np.arange(m)
    seg = np.sort(np.stack([i, (i + 1) % m], axis=1), axis=1) @ np.array([n, 1])
    return np.flatnonzero(~np.isin(seg, keys))


def _recover_boundary(boundary, interior, h):
    """Triangulate; delete interior points encroaching on missing boundary segments until all are
    present. Returns (interior, tris) or raises TriangulationError."""
    m = len(boundary)
    for _ in range(4):
        pts = np.concatenate([boundary, interior])
        tris = _delaunay_inside(pts, m, boundary)
        miss = _missing_segments(tris, m, len(pts))
        if len(miss) == 0:
            return interior, tris
        mid = 0.5 * (boundary[miss] + boundary[(miss + 1) % m])
        rad = 0.5 * np.linalg.norm(boundary[(miss + 1) % m] - boundary[miss], axis=1)
        d = np.linalg.norm(interior[:, None] - mid[None], axis=2) if len(interior) else np.zeros((0, len(miss)))
        bad = (d < 1.05 * rad[None]).any(axis=1)
        if not bad.any():
            break
        interior = interior[~bad]
    raise TriangulationError(f"{len(miss)} boundary segment(s) not recovered by Delaunay; refine them", miss)


def _circumcentres(p, tris):
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    ab, ac = b - a, c - a
    d = 2 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    d = np.where(np.abs(d) < 1e-30, 1e-30, d)
    ab2, ac2 = (ab ** 2).sum(1), (ac ** 2).sum(1)
    ux = (ac[:, 1] * ab2 - ab[:, 1] * ac2) / d
    uy = (ab[:, 0] * ac2 - ac[:, 0] * ab2) / d
    return a + np.stack([ux, uy], axis=1)


def _smooth_step(pts, tris, m):
    """ODT step: interior points (index >= m) -> area-weighted mean of incident circumcentres,
    falling back to the triangle centroid for triangles whose circumcentre leaves the ring."""
    area = np.abs(triangle_areas(pts, tris))
    cc = _circumcentres(pts, tris)
    cen = pts[tris].mean(axis=1)
    far = ~(np.linalg.norm(cc - cen, axis=1) <= np.sqrt(area) * 1.5)  # slivers: unreliable centres
    cc[far] = cen[far]
    num = np.zeros_like(pts)
    den = np.zeros(len(pts))
    for k in range(3):
        np.add.at(num, tris[:, k], cc * area[:, None])
        np.add.at(den, tris[:, k], area)
    new = pts.copy()
    inner = np.arange(len(pts)) >= m
    ok = inner & (den > 0)
    new[ok] = num[ok] / den[ok, None]
    return new


def _spread(cc, r, pts):
    """Candidate points (K, 2), each with its own scale r (K,): at most one per neighbourhood of
    that size and none within 0.3 r of an existing point, largest scale first."""
    near = cKDTree(pts).query(cc)[0]
    kept: list[int] = []
    for i in np.argsort(-r, kind="stable"):
        if near[i] > 0.3 * r[i] and all(np.linalg.norm(cc[i] - cc[j]) > 0.5 * min(r[i], r[j]) for j in kept):
            kept.append(int(i))
    return cc[kept]


def _off_boundary(p, boundary, exact: bool = False):
    """Points (K, 2) inside the polygon and off the diametral circles of boundary segments, so the
    segments stay Delaunay edges once they are inserted: bool (K,). The circles of the 4 nearest
    segment midpoints, or (`exact`) of every segment: where segment lengths vary a lot, a long
    segment's circle reaches past the short segments' midpoints."""
    seg_mid = 0.5 * (boundary + np.roll(boundary, -1, axis=0))
    seg_rad = 0.5 * np.linalg.norm(np.roll(boundary, -1, axis=0) - boundary, axis=1)
    ok = points_in_polygon(p, boundary)
    if not ok.any():
        return ok
    tree = cKDTree(seg_mid)
    if exact:
        near = tree.query_ball_point(p[ok], 1.05 * seg_rad.max())
        ok[ok] = [all(np.linalg.norm(q - seg_mid[j]) > 1.05 * seg_rad[j] for j in js) for q, js in zip(p[ok], near)]
    else:
        d, j = tree.query(p[ok], k=min(4, len(seg_mid)))
        ok[ok] = (d > 1.05 * seg_rad[j]).all(axis=1)
    return ok


def _insertion_points(pts, bad_tris, boundary, h, local: bool):
    """Where to insert points for the bad triangles (K, 3). The first rounds: circumcentres off the
    boundary, one per 0.25 h cell, none within 0.15 h of a point. `local` (later rounds, left with
    triangles finer than the lattice next to a boundary graded down to a tiny edge, spacing.py,
    whose circumcentres those h-sized rules keep out or that crowd a boundary segment nobody may
    split): circumcentres spaced by their circumradius, and for those that crowd the boundary the
    triangle's centroid, spaced by its shortest side."""
    cc = _circumcentres(pts, bad_tris)
    if not local:
        cc = cc[_off_boundary(cc, boundary)]
        if len(cc):  # one point per neighbourhood, none on top of an existing point
            cc = cc[np.unique(np.round(cc / (0.25 * h)).astype(np.int64), axis=0, return_index=True)[1]]
            cc = cc[cKDTree(pts).query(cc)[0] > 0.15 * h]
        return cc
    r = np.minimum(np.linalg.norm(cc - pts[bad_tris[:, 0]], axis=1), h)
    ok = _off_boundary(cc, boundary, exact=True)
    tri = pts[bad_tris]
    cen = tri.mean(axis=1)
    side = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).min(axis=1)
    use_cen = ~ok & _off_boundary(cen, boundary, exact=True)
    p = np.concatenate([cc[ok], cen[use_cen]])
    scale = np.concatenate([r[ok], 0.5 * side[use_cen]])
    return _spread(p, scale, pts) if len(p) else p


def _drop_crowded(pts, bad_tris, m):
    """pts without, per bad triangle whose shortest side joins two interior points (two points
    inserted in different rounds too close together), the later of the two; None if none."""
    tri = pts[bad_tris]
    side = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)  # side k joins vertex k and k+1
    k = side.argmin(axis=1)
    rows = np.arange(len(bad_tris))
    a, b = bad_tris[rows, k], bad_tris[rows, (k + 1) % 3]
    drop = np.maximum(a, b)[(a >= m) & (b >= m)]
    if not len(drop):
        return None
    return np.delete(pts, np.unique(drop), axis=0)


def _refine(pts, tris, m, boundary, dist, h, min_angle, rounds: int = 6):
    """Delaunay refinement: insert the circumcentres of triangles with an angle below
    `min_angle` (skipping any that would fall outside or crowd a boundary segment), re-triangulate,
    repeat. Repairs the slivers that arise where the boundary is much finer than h. Triangles still
    bad after `rounds` rounds, or once the h-sized rules find no point to insert, get up to
    2 x `rounds` more rounds with local spacing (_insertion_points), or where nothing can be
    inserted, lose a crowded interior point (_drop_crowded); a mesh that is good by then (every
    panel of our programs) never reaches them."""
    local = False
    for k in range(3 * rounds):
        bad = triangle_angles(pts, tris).min(1) < min_angle
        if not bad.any():
            break
        local = local or k >= rounds
        cc = _insertion_points(pts, tris[bad], boundary, h, local)
        if not len(cc) and not local:  # the h-sized rules found nothing: the local ones may
            local = True
            cc = _insertion_points(pts, tris[bad], boundary, h, local)
        cand = np.concatenate([pts, cc]) if len(cc) else _drop_crowded(pts, tris[bad], m)
        if cand is None:
            break
        new_tris = _delaunay_inside(cand, m, boundary)
        if len(_missing_segments(new_tris, m, len(cand))):
            break
        pts, tris = cand, new_tris
    return pts, tris


def triangulate_polygon(boundary: np.ndarray, h: float,
                        config: TriangulationConfig = TriangulationConfig()) -> tuple[np.ndarray, np.ndarray]:
    """Quality triangulation of a counter-clockwise closed polyline.

    boundary: (M, 2) points, spacing ~h, no repeated first point. Returns points (N, 2) whose first
    M rows are the boundary unchanged, and counter-clockwise triangles (T, 3) int."""
    boundary = np.asarray(boundary, float)
    dist = BoundaryDistance(boundary, h)
    lattice = hex_lattice(boundary.min(0), boundary.max(0), h)
    lattice = lattice[dist(lattice) >= config.clearance * h]
    interior = lattice[points_in_polygon(lattice, boundary)]
    interior, tris = _recover_boundary(boundary, interior, h)
    m = len(boundary)
    pts = np.concatenate([boundary, interior])
    if config.smoothing_iterations == 0 or len(interior) == 0:
        return _refine(pts, tris, m, boundary, dist, h, config.min_angle)
    # smooth with the connectivity fixed (moves are small on a lattice), then re-triangulate once
    room = np.maximum(dist(interior) - 0.3 * h, 0.0)  # a point that moves less stays inside
    cand = pts.copy()
    for _ in range(config.smoothing_iterations):
        cand = _smooth_step(cand, tris, m)
        step = cand[m:] - interior
        length = np.linalg.norm(step, axis=1)
        cand[m:] = interior + step * np.minimum(1.0, room / np.maximum(length, 1e-300))[:, None]
    new_tris = _delaunay_inside(cand, m, boundary)
    if len(_missing_segments(new_tris, m, len(cand))):
        cand, new_tris = pts, tris  # smoothing pulled a point onto a boundary segment's circle
    return _refine(cand, new_tris, m, boundary, dist, h, config.min_angle)
