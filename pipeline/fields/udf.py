"""Unsigned distance to a triangle mesh (open or closed; garments), clipped, with gradients.

The gradient of the unsigned distance is the unit vector from the closest surface point to the
query, (p - c) / |p - c|. It is undefined on the surface itself (the distance has a kink there):
for a point exactly on the mesh (distance 0, e.g. a surface sample) we return the unit normal of
its triangle (by the triangle's winding; garments wind their normals away from the body), so
every stored gradient is a unit vector. Near the surface it is well defined but flips sign across
it; training losses usually weight the gradient term by the distance or skip d < ~1e-4.
Beyond the clip distance the value is the clip and the gradient still points away from the
closest point (DrapeNet keeps it; a loss may ignore it there).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from . import trigeom
from .query import Closest, MeshQuery


@dataclass
class UdfResult:
    """udf (N,) float64 (m), clipped at the field's clip; gradient (N, 3) float64 unit vectors;
    closest: the unclipped closest points."""

    udf: torch.Tensor
    gradient: torch.Tensor
    closest: Closest


class UnsignedDistanceField:
    """Unsigned distance queries to one mesh, structures built once.

    Args:
        vertices: (V, 3) metres; faces: (F, 3) int (any triangle soup: open, several shells).
        clip: values above this (m) are clipped to it (None: no clipping).
        device, backend, threads: see `query.MeshQuery`.
    """

    def __init__(self, vertices, faces, *, clip: float | None = 0.1, device: str | torch.device = "cpu",
                 backend: str = "auto", threads: int = 0) -> None:
        if clip is not None and clip <= 0:
            raise ValueError(f"clip must be > 0 or None, got {clip}")
        self.clip = clip
        self.query = MeshQuery(vertices, faces, device=device, backend=backend, threads=threads)
        self.device = self.query.device

    def __call__(self, points) -> UdfResult:
        """Unsigned distances of points (N, 3) (m); see `UdfResult`."""
        c = self.query.closest(trigeom.as_tensor(points, self.device).reshape(-1, 3))
        udf = c.distance if self.clip is None else c.distance.clamp(max=self.clip)
        return UdfResult(udf=udf, gradient=c.direction, closest=c)
