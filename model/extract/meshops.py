"""Mesh clean-up and measures used by the extractors and their tests (numpy + torch, no scipy)."""
from __future__ import annotations

import numpy as np
import torch

from core.mesh import (boundary_edge_loops, compact, drop_degenerate, drop_small_components,  # noqa: F401 (re-exported)
                       sample_surface, surface_points)


def boundary_loop_edges(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boundary edges (B, 2) of a mesh (edges used by one face), the loop of each (B,) (a
    component of those edges), numbered by decreasing perimeter, and per loop (perimeter m,
    area m^2) (L, 2). Area: of the fan from the loop's centroid over its edges (a hole's patch;
    exact for a planar loop that is star-shaped from its centroid)."""
    border, label = boundary_edge_loops(faces)
    if len(border) == 0:
        return border, label, np.zeros((0, 2))
    a, b = vertices[border[:, 0]].astype(np.float64), vertices[border[:, 1]].astype(np.float64)
    length = np.linalg.norm(b - a, axis=1)
    k = int(label.max()) + 1
    perimeter = np.bincount(label, length, k)
    centre = np.stack([np.bincount(label, (a + b)[:, i] / 2 * length, k) for i in range(3)], 1)
    centre /= np.maximum(perimeter, 1e-12)[:, None]
    fan = 0.5 * np.linalg.norm(np.cross(a - centre[label], b - centre[label]), axis=1)
    area = np.bincount(label, fan, k)
    order = np.argsort(-perimeter, kind="stable")
    rank = np.empty(k, np.int64)
    rank[order] = np.arange(k)
    return border, rank[label], np.stack([perimeter[order], area[order]], 1)


def boundary_loop_sizes(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[float, float]]:
    """(perimeter m, area m^2) of every boundary loop, largest perimeter first
    (`boundary_loop_edges`)."""
    return [(float(p), float(a)) for p, a in boundary_loop_edges(vertices, faces)[2]]


#: A garment is whole when its boundary loops exceed its design's openings by at most
#: EXTRA_LOOPS and no loop beyond the openings encloses more than MAX_HOLE_M2.
EXTRA_LOOPS, MAX_HOLE_M2 = 2, 1e-4


def hole_report(vertices: np.ndarray, faces: np.ndarray, openings: int) -> dict[str, float | int | bool]:
    """Holes of an extracted garment whose design has `openings` openings (neck, sleeves, hem...;
    the boundary loops of its sewn drape): the `openings` longest boundary loops are taken as
    those, every other loop is a hole. Returns boundary_loops, openings, holes, the largest
    hole's area (cm^2) and perimeter (cm), and whole (EXTRA_LOOPS, MAX_HOLE_M2)."""
    loops = boundary_loop_sizes(vertices, faces)
    holes = loops[openings:]
    area = max((a for _, a in holes), default=0.0)
    perimeter = max((p for p, _ in holes), default=0.0)
    return {"boundary_loops": len(loops), "openings": int(openings), "holes": len(holes),
            "largest_hole_cm2": round(area * 1e4, 3), "largest_hole_perimeter_cm": round(perimeter * 100, 2),
            "whole": len(faces) > 0 and len(holes) <= EXTRA_LOOPS and area <= MAX_HOLE_M2}


def nearest_distance(a: np.ndarray, b: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(len(a),) distance from each point of a (N, 3) to its nearest point of b (M, 3)."""
    ta = torch.as_tensor(a, dtype=torch.float32)
    tb = torch.as_tensor(b, dtype=torch.float32)
    out = [torch.cdist(ta[s:s + chunk], tb).min(1).values for s in range(0, len(ta), chunk)]
    return torch.cat(out).numpy() if out else np.zeros(0)


def chamfer(a_vertices: np.ndarray, a_faces: np.ndarray, b_vertices: np.ndarray, b_faces: np.ndarray,
            n: int = 20000, seed: int = 0) -> dict[str, float]:
    """Symmetric chamfer distance (m) between two meshes from n area samples on each: the mean
    of both one-sided mean nearest-sample distances, and each side's mean and 95th percentile."""
    rng = np.random.default_rng(seed)
    pa = surface_points(a_vertices, a_faces, *sample_surface(a_vertices, a_faces, n, rng))
    pb = surface_points(b_vertices, b_faces, *sample_surface(b_vertices, b_faces, n, rng))
    ab, ba = nearest_distance(pa, pb), nearest_distance(pb, pa)
    return {"chamfer": float(0.5 * (ab.mean() + ba.mean())), "a_to_b": float(ab.mean()),
            "b_to_a": float(ba.mean()), "a_to_b_p95": float(np.quantile(ab, 0.95)),
            "b_to_a_p95": float(np.quantile(ba, 0.95))}
