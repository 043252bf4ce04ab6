"""Coarse-to-fine (narrow-band) evaluation of a distance field on a grid: only the samples near
the surface go through the network at full resolution.

    values, stats = evaluate_banded(field, grid, device)   # (X, Y, Z), like grid.evaluate

1. The field is evaluated on a grid `coarse` times coarser (the same box, its last layer past the
   fine grid's end where the sizes do not divide). An even `coarse` goes down by halvings, each
   level banded like the next (4: every 4th sample, then a band at 2, then a band at 1), so
   every level evaluates only a band about its own cell size wide.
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

from model.extract.grid import Field, GridConfig, lattice_points


def _run(field: Field, points: torch.Tensor, chunk: int) -> torch.Tensor:
    out = torch.empty(len(points), device=points.device)
    with torch.no_grad():
        for s in range(0, len(points), chunk):
            out[s:s + chunk] = field(points[s:s + chunk]).float()
    return out


def evaluate_banded(field: Field, grid: GridConfig, device: torch.device | str = "cpu", coarse: int = 4,
                    margin: float = 2.0) -> tuple[torch.Tensor, dict[str, int]]:
    """Field values (X, Y, Z) on the grid (module doc) and the counts of points evaluated
    ({"coarse": ..., "fine": ..., "dense": X * Y * Z}; "coarse" counts every level above the finest)."""
    lo = torch.tensor(grid.lo, device=device)
    values, counts = _banded(field, lo, grid.spacing, grid.shape, coarse, margin, grid.chunk,
                             fine_points=grid.points)
    return values, {"coarse": sum(counts[1:]), "fine": counts[0], "dense": math.prod(grid.shape)}


def _banded(field: Field, lo: torch.Tensor, h: float, shape: tuple[int, ...], coarse: int, margin: float,
            chunk: int, fine_points=None) -> tuple[torch.Tensor, list[int]]:
    """Values on the grid (lo, h, shape) and the points evaluated per level, finest first.

    An even `coarse` is reached by halvings (a band per level: the level above is itself banded,
    so each level evaluates only a band about its own cell size wide); an odd one in one step.
    Values of the level above that were interpolated lie in cells with no surface, where they are
    at least that level's threshold (twice this one's) and of one sign, so this level's near test
    stays right on them.
    """
    device = lo.device
    points = fine_points or (lambda index: lattice_points(lo, h, shape, index))
    if coarse <= 1:
        return _run(field, points(torch.arange(math.prod(shape), device=device)), chunk).view(*shape), \
            [math.prod(shape)]
    step = 2 if coarse % 2 == 0 else coarse
    m = tuple(math.ceil((n - 1) / step) + 1 for n in shape)  # samples per axis of the level above
    cv, counts = _banded(field, lo, step * h, m, coarse // step, margin, chunk)
    # near cells: a corner within margin half-diagonals; the fine samples of near cells (faces
    # included: a sample on a cell face belongs to both cells it touches) make the band
    low = -torch.nn.functional.max_pool3d(-cv.abs()[None, None], 2, stride=1)[0, 0]  # (m-1)^3 min over corners
    near = low < margin * 0.5 * math.sqrt(3.0) * step * h
    full = [(k - 1) * step + 1 for k in m]
    values = torch.nn.functional.interpolate(cv[None, None], size=full, mode="trilinear", align_corners=True)[0, 0]
    values = values[:shape[0], :shape[1], :shape[2]].contiguous()
    i = [torch.arange(n, device=device) for n in shape]
    upper = [torch.clamp(a // step, max=k - 2) for a, k in zip(i, m)]
    lower = [torch.clamp((a + step - 1) // step - 1, min=0) for a in i]
    in_band = torch.zeros(shape, dtype=torch.bool, device=device)
    for cx in (upper[0], lower[0]):
        for cy in (upper[1], lower[1]):
            for cz in (upper[2], lower[2]):
                in_band |= near[cx[:, None, None], cy[None, :, None], cz[None, None, :]]
    index = torch.nonzero(in_band.reshape(-1))[:, 0]
    values.view(-1)[index] = _run(field, points(index), chunk)
    return values, [len(index)] + counts
