"""Sample mixes (how many query points of which kind) and the query points they generate.

A mix is surface points, near-surface points (surface points plus isotropic Gaussian noise, one
count per sigma) and uniform points in the mesh's padded bounding box. Every point carries its
`group`: 0 surface, 1 + k near sigma k, `UNIFORM` uniform (stored in the shards so that a loss
can weight the groups).

Defaults: DESIGN.md section 6 (DrapeNet's UDF mix; DeepSDF's ~94% near-surface SDF mix, its two
sigmas rescaled to metres for a human body: 5 mm resolves facial detail, 3 cm the band around it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.mesh import sample_surface, surface_points

from .config import UNIFORM, SdfMix, UdfMix


@dataclass
class QueryPoints:
    """points (N, 3) float64 (m); group (N,) uint8 (0 surface, 1 + k near sigma k, UNIFORM);
    face (N,) int64 the surface triangle a surface/near point came from (-1 for uniform);
    bary (N, 3) float64 its barycentrics there (0 for uniform)."""

    points: np.ndarray
    group: np.ndarray
    face: np.ndarray
    bary: np.ndarray


def mix_points(vertices: np.ndarray, faces: np.ndarray, mix: SdfMix | UdfMix, rng: np.random.Generator,
               face_weights: np.ndarray | None = None, box: tuple[np.ndarray, np.ndarray] | None = None
               ) -> QueryPoints:
    """Query points of `mix` around the mesh (vertices (V, 3) m, faces (F, 3)); surface and near
    points are area-weighted (times the optional per-face `face_weights` (F,)). Uniform points
    fill the mesh's padded bounding box, grown to hold `box` (lo (3,), hi (3,)) if given: a
    field is only known where it was sampled, so the box should cover where it is extracted."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    counts = (mix.surface_count, *mix.near_counts)
    n_surface = int(sum(counts))
    # 1. One batch of surface samples for the surface and every near group.
    face, bary = sample_surface(v, f, n_surface, rng, face_weights)
    base = surface_points(v, f, face, bary)
    group = np.repeat(np.arange(len(counts), dtype=np.uint8), counts)
    sigma = np.concatenate([[0.0], np.asarray(mix.near_sigmas, np.float64)])[group]
    near = base + rng.standard_normal(base.shape) * sigma[:, None]
    # 2. Uniform points in the padded bounding box.
    lo, hi = v.min(0) - mix.bbox_padding, v.max(0) + mix.bbox_padding
    if box is not None:
        lo, hi = np.minimum(lo, np.asarray(box[0], np.float64)), np.maximum(hi, np.asarray(box[1], np.float64))
    uniform = rng.uniform(lo, hi, size=(int(mix.uniform_count), 3))
    return QueryPoints(points=np.concatenate([near, uniform]),
                       group=np.concatenate([group, np.full(len(uniform), UNIFORM, np.uint8)]),
                       face=np.concatenate([face, np.full(len(uniform), -1, np.int64)]),
                       bary=np.concatenate([bary, np.zeros((len(uniform), 3))]))
