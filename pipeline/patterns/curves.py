"""Edge geometry: evaluate, measure and resample straight, Bezier and circular-arc edges.

All points are 2-D panel coordinates in metres, arrays of shape (..., 2). Arc-length
parametrisation uses a dense polyline (`DENSE` samples per curve), accurate to ~1e-6 relative
for the gentle curves of garment outlines.
"""
from __future__ import annotations

import numpy as np

from .model import Edge, Panel

DENSE = 256


def _arc_frame(p0: np.ndarray, mid: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Circle through p0, mid, p1: (centre (2,), radius, start angle, signed sweep) with the sweep
    passing through `mid`. Raises ValueError for collinear points."""
    a, b, c = p0, mid, p1
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-14:
        raise ValueError("arc control point is collinear with its endpoints")
    sa, sb, sc = a @ a, b @ b, c @ c
    centre = np.array([sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1]),
                       sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])]) / d
    ang = [np.arctan2(*(q - centre)[::-1]) for q in (a, b, c)]
    ccw = (ang[2] - ang[0]) % (2 * np.pi)           # sweep going counter-clockwise
    via_mid = (ang[1] - ang[0]) % (2 * np.pi) < ccw  # is mid on that counter-clockwise path?
    sweep = ccw if via_mid else ccw - 2 * np.pi
    return centre, float(np.linalg.norm(a - centre)), float(ang[0]), float(sweep)


def eval_edge(p0, p1, edge: Edge, t: np.ndarray) -> np.ndarray:
    """Points at curve parameters t (k,) in [0, 1]: (k, 2). Not arc-length uniform for Beziers."""
    p0, p1, t = np.asarray(p0, float), np.asarray(p1, float), np.asarray(t, float)[:, None]
    c = np.asarray(edge.controls, float).reshape(-1, 2)
    if edge.kind == "line":
        return p0 + t * (p1 - p0)
    if edge.kind == "quadratic":
        return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c[0] + t ** 2 * p1
    if edge.kind == "cubic":
        return ((1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c[0] + 3 * (1 - t) * t ** 2 * c[1] + t ** 3 * p1)
    centre, r, a0, sweep = _arc_frame(p0, c[0], p1)
    ang = a0 + t[:, 0] * sweep
    return centre + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def dense_edge(p0, p1, edge: Edge, n: int = DENSE) -> np.ndarray:
    """Polyline of the edge with n+1 points (n segments; 1 segment for straight edges)."""
    return eval_edge(p0, p1, edge, np.linspace(0.0, 1.0, 2 if edge.kind == "line" else n + 1))


def polyline_length(pts: np.ndarray) -> float:
    """Length of a polyline (k, 2)."""
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def edge_length(p0, p1, edge: Edge) -> float:
    """Arc length of the edge in metres (exact for lines and arcs, ~1e-6 relative for Beziers)."""
    if edge.kind == "line":
        return float(np.linalg.norm(np.asarray(p1, float) - np.asarray(p0, float)))
    if edge.kind == "arc":
        _, r, _, sweep = _arc_frame(np.asarray(p0, float), np.asarray(edge.controls[0], float), np.asarray(p1, float))
        return r * abs(sweep)
    return polyline_length(dense_edge(p0, p1, edge))


def resample_edge(p0, p1, edge: Edge, segments: int) -> np.ndarray:
    """`segments + 1` points at equal arc-length spacing from p0 to p1 (endpoints exact): (k, 2)."""
    segments = max(int(segments), 1)
    if edge.kind == "line":
        return eval_edge(p0, p1, edge, np.linspace(0.0, 1.0, segments + 1))
    t = np.linspace(0.0, 1.0, DENSE * 4 + 1)
    pts = eval_edge(p0, p1, edge, t)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    t_eq = np.interp(np.linspace(0.0, s[-1], segments + 1), s, t)
    out = eval_edge(p0, p1, edge, t_eq)
    out[0], out[-1] = p0, p1
    return out


def resample_edge_at(p0, p1, edge: Edge, fractions: np.ndarray) -> np.ndarray:
    """Points at arc-length fractions (k,) in [0, 1] of the edge (endpoints exact): (k, 2)."""
    f = np.asarray(fractions, float)
    if edge.kind == "line":
        out = eval_edge(p0, p1, edge, f)
    else:
        t = np.linspace(0.0, 1.0, DENSE * 4 + 1)
        pts = eval_edge(p0, p1, edge, t)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        out = eval_edge(p0, p1, edge, np.interp(f * s[-1], s, t))
    out[f == 0.0], out[f == 1.0] = p0, p1
    return out


def panel_edge_lengths(panel: Panel) -> np.ndarray:
    """Arc length of every edge of `panel`: (n,)."""
    return np.array([edge_length(*panel.edge_endpoints(i), e) for i, e in enumerate(panel.edges)])


def panel_outline(panel: Panel, n: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Closed dense outline without the repeated first point: points (k, 2) and, per point, the
    index of the edge it starts (k,)."""
    pts, ids = [], []
    for i, e in enumerate(panel.edges):
        seg = dense_edge(*panel.edge_endpoints(i), e, n)[:-1]
        pts.append(seg)
        ids.append(np.full(len(seg), i))
    return np.concatenate(pts), np.concatenate(ids)


def polygon_area(pts: np.ndarray) -> float:
    """Signed shoelace area of a closed polygon (k, 2); positive when counter-clockwise."""
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def panel_area(panel: Panel) -> float:
    """Signed area of the panel outline (m^2), from a fine polyline (curves at 1024 samples)."""
    return polygon_area(panel_outline(panel, 1024)[0])


def arc_to_radius_flags(p0, mid, p1) -> tuple[float, bool, bool]:
    """GarmentCode-style circle description of an arc: (radius, large_arc, right), where `right`
    means the arc bulges to the right of the direction p0 -> p1."""
    p0, mid, p1 = (np.asarray(x, float) for x in (p0, mid, p1))
    centre, r, _, sweep = _arc_frame(p0, mid, p1)
    chord = p1 - p0
    side = chord[0] * (mid - p0)[1] - chord[1] * (mid - p0)[0]  # > 0: mid left of the chord
    return r, bool(abs(sweep) > np.pi), bool(side < 0)


def arc_from_radius_flags(p0, p1, radius: float, large_arc: bool, right: bool) -> np.ndarray:
    """The arc's halfway point from (radius, large_arc, right) (inverse of arc_to_radius_flags)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    chord = p1 - p0
    half = 0.5 * np.linalg.norm(chord)
    if half <= 0 or radius < half * (1 - 1e-9):
        raise ValueError(f"arc radius {radius} is shorter than half the chord {half}")
    h = np.sqrt(max(radius ** 2 - half ** 2, 0.0))
    sagitta = radius + h if large_arc else radius - h
    left = np.array([-chord[1], chord[0]]) / (2 * half)
    return 0.5 * (p0 + p1) + (-sagitta if right else sagitta) * left
