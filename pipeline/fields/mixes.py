"""Sample mixes (how many query points of which kind) and the query points they generate.

A mix is surface points, near-surface points (surface points plus isotropic Gaussian noise, one
count per sigma) and uniform points in the mesh's padded bounding box. Every point carries its
`group`: 0 surface, 1 + k near sigma k, `UNIFORM` uniform (stored in the shards so that a loss
can weight the groups).

Defaults: DESIGN.md section 6 (DrapeNet's UDF mix; DeepSDF's ~94% near-surface SDF mix, its two
sigmas rescaled to metres for a human body: 5 mm resolves facial detail, 3 cm the band around it).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.dag.config import doc_field

from .trigeom import sample_surface

UNIFORM = 255  # group label of uniform points
BODY_NEAR = 253  # group label of clothing-UDF points near the body skin (UdfMix.body_near_count)


def _check_mix(surface: int, near_counts, near_sigmas, uniform: int, padding: float) -> None:
    if len(near_counts) != len(near_sigmas):
        raise ValueError(f"near_counts {near_counts} and near_sigmas {near_sigmas} must have the same length")
    if len(near_counts) > 250:
        raise ValueError("at most 250 near-surface sigmas")
    if min((surface, uniform, *near_counts)) < 0 or any(s <= 0 for s in near_sigmas) or padding < 0:
        raise ValueError("counts must be >= 0, sigmas > 0 and the padding >= 0")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SdfMix:
    """Query points of identity SDF samples (default 250k: 94% near the surface)."""

    surface_count: int = doc_field("points on the surface (sdf 0)", 0)
    near_counts: tuple[int, ...] = doc_field("near-surface points per sigma", (117_500, 117_500))
    near_sigmas: tuple[float, ...] = doc_field("standard deviation (m) of the isotropic offset per near group",
                                               (0.005, 0.03))
    uniform_count: int = doc_field("points uniform in the padded bounding box", 15_000)
    bbox_padding: float = doc_field("padding (m) of the bounding box around the mesh", 0.1)

    def __post_init__(self) -> None:
        _check_mix(self.surface_count, self.near_counts, self.near_sigmas, self.uniform_count, self.bbox_padding)

    @property
    def total(self) -> int:
        return self.surface_count + sum(self.near_counts) + self.uniform_count


@dataclasses.dataclass(frozen=True, kw_only=True)
class UdfMix:
    """Query points of clothing UDF samples (default: DrapeNet's 750k)."""

    surface_count: int = doc_field("points on the surface (udf 0, gradient = the triangle normal)", 250_000)
    near_counts: tuple[int, ...] = doc_field("near-surface points per sigma", (250_000, 200_000, 25_000))
    near_sigmas: tuple[float, ...] = doc_field("standard deviation (m) of the isotropic offset per near group",
                                               (0.003, 0.01, 0.1))
    uniform_count: int = doc_field("points uniform in the padded bounding box", 25_000)
    bbox_padding: float = doc_field("padding (m) of the bounding box around the mesh", 0.1)
    clip: float = doc_field("unsigned distances are clipped at this value (m)", 0.1)
    body_near_count: int = doc_field(
        "points near the body skin (where other garments lie: without them a shared network lets one "
        "garment's surface leak into another's code); used when the body is given", 0)
    body_near_sigma: float = doc_field("standard deviation (m) of the body-near points' offsets", 0.03)

    def __post_init__(self) -> None:
        _check_mix(self.surface_count, self.near_counts, self.near_sigmas, self.uniform_count, self.bbox_padding)
        if self.clip <= 0:
            raise ValueError(f"clip must be > 0, got {self.clip}")

    @property
    def total(self) -> int:
        return self.surface_count + sum(self.near_counts) + self.uniform_count + self.body_near_count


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
    base = np.einsum("nc,ncd->nd", bary, v[f[face]])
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
