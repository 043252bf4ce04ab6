"""Coarse-to-fine (narrow-band) evaluation of a distance field on a grid: only the samples near
the surface go through the network at full resolution.

    values, stats = evaluate_banded(field, grid, device)   # (X, Y, Z), like grid.evaluate

1. The field is evaluated on a grid `coarse` times coarser (the same box, its last layer past the
   fine grid's end where the sizes do not divide).
2. A coarse cell is near the surface when one of its corners is within `margin` half-diagonals
   of it (|f| < margin * sqrt(3) / 2 * coarse * h): every point of a cell is within half a
   diagonal of a corner and a distance field changes by at most the distance moved
   (1-Lipschitz), so a cell whose corners are all farther holds no surface; `margin` > 1 leaves
   room for learned fields that are only roughly Lipschitz. The fine samples of the near cells
   (faces included) make the band.
3. The fine samples in the band are evaluated; the rest take the coarse field, trilinearly
   upsampled: far from the surface only the sign (SDF) or "far" (UDF) matters, and both are
   right there.
Inside the band the values are the dense evaluation's, so the meshes are the same wherever the
band holds the surface.
"""
from __future__ import annotations

import math

import torch

from model.extract.grid import Field, GridConfig


def _run(field: Field, points: torch.Tensor, chunk: int) -> torch.Tensor:
    out = torch.empty(len(points), device=points.device)
    with torch.no_grad():
        for s in range(0, len(points), chunk):
            out[s:s + chunk] = field(points[s:s + chunk]).float()
    return out


def evaluate_banded(field: Field, grid: GridConfig, device: torch.device | str = "cpu", coarse: int = 4,
                    margin: float = 2.0) -> tuple[torch.Tensor, dict[str, int]]:
    """Field values (X, Y, Z) on the grid (module doc) and the counts of points evaluated
    ({"coarse": ..., "fine": ..., "dense": X * Y * Z})."""
    shape = grid.shape
    h = grid.spacing
    lo = torch.tensor(grid.lo, device=device)
    m = [math.ceil((n - 1) / coarse) + 1 for n in shape]  # coarse samples per axis
    axes = [torch.arange(k, device=device, dtype=torch.float32) * coarse * h for k in m]
    cx, cy, cz = torch.meshgrid(*axes, indexing="ij")
    coarse_pts = torch.stack([cx, cy, cz], -1).reshape(-1, 3) + lo
    cv = _run(field, coarse_pts, grid.chunk).view(*m)
    # near cells: a corner within margin cell diagonals; dilated by a cell (band edges, corners shared)
    low = -torch.nn.functional.max_pool3d(-cv.abs()[None, None], 2, stride=1)[0, 0]  # (m-1)^3 min over corners
    near = low < margin * 0.5 * math.sqrt(3.0) * coarse * h
    # fine values: the coarse field upsampled, then the band evaluated exactly
    full = [(k - 1) * coarse + 1 for k in m]
    values = torch.nn.functional.interpolate(cv[None, None], size=full, mode="trilinear", align_corners=True)[0, 0]
    values = values[:shape[0], :shape[1], :shape[2]].contiguous()
    # a fine sample on a coarse cell's face belongs to both cells it touches
    i = [torch.arange(n, device=device) for n in shape]
    upper = [torch.clamp(a // coarse, max=k - 2) for a, k in zip(i, m)]
    lower = [torch.clamp((a + coarse - 1) // coarse - 1, min=0) for a in i]
    in_band = torch.zeros(shape, dtype=torch.bool, device=device)
    for cx in (upper[0], lower[0]):
        for cy in (upper[1], lower[1]):
            for cz in (upper[2], lower[2]):
                in_band |= near[cx[:, None, None], cy[None, :, None], cz[None, None, :]]
    index = torch.nonzero(in_band.reshape(-1))[:, 0]
    flat = values.view(-1)
    flat[index] = _run(field, grid.points(index), grid.chunk)
    return values, {"coarse": int(cv.numel()), "fine": int(len(index)), "dense": math.prod(shape)}
