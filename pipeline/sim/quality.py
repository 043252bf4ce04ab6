"""Quality metrics of a draped or posed garment, as data, and the pass/fail check.

Methods (float64 geometry):
  penetration       a cloth vertex penetrates if its winding number w.r.t. the closed skin is
                    in (0.5, 1.5] (igl.fast_winding_number); depth = -signed distance
                    (igl.signed_distance). Above 1.5 it lies inside two overlapping parts of the
                    posed body (the skin's own self-intersection, e.g. thigh and belly when
                    sitting): counted as in_body_overlap, reported and not gated, since no cloth
                    position there is outside the body.
  crossing edges    a cloth edge with both ends outside the body whose segment runs inside the skin
                    (exact segment-triangle test: one ray per edge, direction = the edge vector,
                    through igl's AABB tree; hits at parameter t in [0, 1] lie on the segment and
                    pair up into entry/exit; counted when the inside length exceeds a tolerance,
                    default 3 mm). It catches body parts poking between cloth vertices.
  self-intersection pairs of cloth triangles that share no vertex and intersect (each edge of one
                    against the other triangle, Moller-Trumbore, both ways; coplanar contact is
                    not counted). Candidates: triangles whose bounding spheres overlap (k-d tree).
  stretch           edge length / rest length (rest from the pattern's 2-D coordinates).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .config import QualityThresholds
from .garment import ClothMesh


def inside_points(body_v: np.ndarray, body_f: np.ndarray, x: np.ndarray,
                  winding: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """(ids (K,), depths (K,) m, in_overlap) of points x (N, 3) inside the closed mesh (body_v,
    body_f): winding number in (0.5, 1.5]. A point whose winding number exceeds 1.5 lies where two
    parts of the body occupy the same space (an LBS-posed body's thigh sunk into its belly when
    sitting): no position there is outside the body, so such points are only counted (in_overlap).
    `winding` (N,): the points' winding numbers if already computed. The gate (`penetration`) and
    the collision-resolution pass (`pipeline.sim.resolve`) both use it."""
    import igl

    bv, bf = np.asarray(body_v, np.float64), np.asarray(body_f, np.int64)
    x = np.asarray(x, np.float64)
    w = igl.fast_winding_number(bv, bf, x) if winding is None else winding
    ids, overlap = np.nonzero((w > 0.5) & (w <= 1.5))[0], int((w > 1.5).sum())
    if not len(ids):
        return ids, np.zeros(0), overlap
    d = igl.signed_distance(x[ids], bv, bf, sign_type=igl.SIGNED_DISTANCE_TYPE_UNSIGNED)[0]
    return ids, np.abs(d), overlap


def penetration(body_v: np.ndarray, body_f: np.ndarray, x: np.ndarray,
                winding: np.ndarray | None = None) -> tuple[int, float, int]:
    """(count, max depth m, in_overlap) of points x (N, 3) inside the closed mesh (see
    `inside_points`: points in two overlapping body parts are counted apart, not in count or depth)."""
    ids, depth, overlap = inside_points(body_v, body_f, x, winding)
    return int(len(ids)), float(depth.max(initial=0.0)), overlap


def crossing_edges(body_v: np.ndarray, body_f: np.ndarray, x: np.ndarray, edges: np.ndarray,
                   outside: np.ndarray | None = None, min_inside: float = 0.0) -> int:
    """Edges (E, 2) of points x (N, 3) with both ends outside (bool (N,), default: by winding
    number) whose segment runs more than `min_inside` (m) inside the closed surface (body_v,
    body_f): the inside length is the sum over entry/exit pairs of the sorted surface hits."""
    import igl

    bv, bf = np.asarray(body_v, np.float64), np.asarray(body_f, np.int64)
    x = np.asarray(x, np.float64)
    if outside is None:
        outside = igl.fast_winding_number(bv, bf, x) <= 0.5
    e = edges[outside[edges[:, 0]] & outside[edges[:, 1]]]
    if not len(e):
        return 0
    tree = igl.AABB()
    tree.init(bv, bf)
    hits = tree.intersect_ray(bv, bf, x[e[:, 0]], x[e[:, 1]] - x[e[:, 0]])
    length = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    count = 0
    for row, n in zip(hits, length):
        t = np.sort([h[1] for h in row if 0.0 <= h[1] <= 1.0])
        if len(t) and (t[1::2] - t[0:len(t) - 1:2][:len(t[1::2])]).sum() * n >= min_inside:
            count += 1
    return count


def _segment_hits(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(P,) bool: segment p0-p1 meets triangle abc (all (P, 3)), Moller-Trumbore."""
    d, e1, e2 = p1 - p0, b - a, c - a
    h = np.cross(d, e2)
    det = (e1 * h).sum(1)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * (s * h).sum(1)
    q = np.cross(s, e1)
    v = inv * (d * q).sum(1)
    t = inv * (e2 * q).sum(1)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def self_intersections(x: np.ndarray, faces: np.ndarray, chunk: int = 200_000) -> int:
    """Number of intersecting pairs of triangles (F, 3) of points x (N, 3) sharing no vertex."""
    from scipy.spatial import cKDTree

    x, f = np.asarray(x, np.float64), np.asarray(faces, np.int64)
    tri = x[f]  # (F, 3, 3)
    centre = tri.mean(1)
    radius = np.sqrt(((tri - centre[:, None]) ** 2).sum(2)).max(1)
    pairs = cKDTree(centre).query_pairs(2.0 * float(radius.max()), output_type="ndarray")
    if not len(pairs):
        return 0
    i, j = pairs[:, 0], pairs[:, 1]
    near = np.sqrt(((centre[i] - centre[j]) ** 2).sum(1)) <= radius[i] + radius[j]
    shared = (f[i][:, :, None] == f[j][:, None, :]).any((1, 2))
    i, j = i[near & ~shared], j[near & ~shared]
    count = 0
    for lo in range(0, len(i), chunk):
        ti, tj = tri[i[lo:lo + chunk]], tri[j[lo:lo + chunk]]
        hit = np.zeros(len(ti), bool)
        for s, t in ((ti, tj), (tj, ti)):
            for k in range(3):
                hit |= _segment_hits(s[:, k], s[:, (k + 1) % 3], t[:, 0], t[:, 1], t[:, 2])
        count += int(hit.sum())
    return count


def stretch(cloth: ClothMesh, x: np.ndarray | None = None) -> tuple[float, float]:
    """(max, mean) edge length / rest length of the cloth at positions x (default its vertices)."""
    x = cloth.vertices if x is None else np.asarray(x, np.float64)
    e, rest = cloth.rest_edges()
    ratio = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1) / np.maximum(rest, 1e-12)
    return float(ratio.max()), float(ratio.mean())


def garment_metrics(cloth: ClothMesh, body_v: np.ndarray, body_f: np.ndarray,
                    x: np.ndarray | None = None, crossing_min_inside: float = 0.003) -> dict[str, Any]:
    """All geometric metrics of the garment `cloth` at positions x (default its vertices) on the
    closed skin (body_v (V, 3), body_f (F, 3)); JSON-ready. An edge counts as crossing the body
    when more than `crossing_min_inside` (m) of it lies inside (a chord grazing a tightly curved
    crease by a millimetre is not a visible defect; an arm through the sleeve is)."""
    import igl

    x = cloth.vertices if x is None else np.asarray(x, np.float64)
    bv, bf = np.asarray(body_v, np.float64), np.asarray(body_f, np.int64)
    winding = igl.fast_winding_number(bv, bf, x)
    outside = winding <= 0.5
    count, depth, overlap = penetration(bv, bf, x, winding)
    s_max, s_mean = stretch(cloth, x)
    pairs = self_intersections(x, cloth.faces)
    return {"penetrating": count, "max_depth": depth, "in_body_overlap": overlap,
            "crossing_edges": crossing_edges(bv, bf, x, cloth.rest_edges()[0], outside, crossing_min_inside),
            "self_intersections": pairs, "self_intersection_ratio": pairs / len(cloth.faces),
            "max_stretch": s_max, "mean_stretch": s_mean}


def check_quality(metrics: dict[str, Any], t: QualityThresholds = QualityThresholds()) -> tuple[bool, str]:
    """(ok, reason): the first failed limit, a simulation failure (metrics['failure']), or
    (True, "ok"). Missing metrics are not checked."""
    if metrics.get("failure"):
        return False, str(metrics["failure"])
    limits = [("penetrating", t.max_penetrating, "cloth vertices inside the body"),
              ("max_depth", t.max_depth, "m deepest penetration"),
              ("crossing_edges", t.max_crossing_edges, "cloth edges through the body"),
              ("self_intersection_ratio", t.max_self_intersection_ratio, "self-intersecting pairs per triangle"),
              ("max_stretch", t.max_stretch, "largest stretch ratio"),
              ("mean_stretch", t.max_mean_stretch, "mean stretch ratio"),
              ("seam_gap", t.max_seam_gap, "m largest seam gap before welding"),
              ("drop", t.max_drop, "m the garment's top slid down from where it was placed")]
    for key, limit, what in limits:
        if key in metrics and metrics[key] is not None and metrics[key] > limit:
            return False, f"{metrics[key]:.4g} {what} > {limit:g} ({key})"
    if t.require_settled and metrics.get("settled") is False:
        return False, f"not settled within its budget of {metrics.get('frames', '?')} frames"
    return True, "ok"


def judge_drape(result, body_v: np.ndarray, body_f: np.ndarray, t: QualityThresholds = QualityThresholds(),
                **extra) -> tuple[bool, str, dict[str, Any]]:
    """(ok, reason, metrics) of a DrapeResult on the closed skin (body_v, body_f): a simulation
    failure is reported as such (no geometry measured), else the garment's metrics at the gate.
    `extra` (e.g. attempt=1) is added to the metrics. The drape stage and the coverage benchmark
    judge with this one function."""
    metrics = {**result.metrics, **extra}
    if result.failure:
        return False, f"simulation failed: {result.failure}", metrics
    metrics.update(garment_metrics(result.garment, body_v, body_f))
    ok, reason = check_quality(metrics, t)
    return ok, reason if ok else f"quality gate: {reason}", metrics


def judge_pose(garment: ClothMesh, frame, body_f: np.ndarray, t: QualityThresholds = QualityThresholds()) -> dict:
    """{"metrics", "ok", "reason"[, "quality"]} of one PoseFrame of `garment` (its posed body
    with faces body_f): the simulation's failure, else the posed garment's metrics at the gate."""
    entry = {"metrics": frame.metrics, "ok": False, "reason": frame.failure or ""}
    if not frame.failure:
        entry["quality"] = garment_metrics(garment, frame.body_vertices, body_f, x=frame.garment_vertices)
        entry["ok"], entry["reason"] = check_quality({**frame.metrics, **entry["quality"]}, t)
    return entry
