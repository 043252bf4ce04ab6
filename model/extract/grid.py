"""Regular sampling grids and chunked evaluation of implicit fields on them (any device)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

Field = Callable[[torch.Tensor], torch.Tensor]
"""An implicit field: points (P, 3) m -> values (P,)."""


@dataclass(frozen=True, kw_only=True)
class GridConfig:
    """A box sampled with one spacing on every axis."""

    resolution: int = 256
    """Sample points along the box's longest side (the others get the same spacing)."""
    lo: tuple[float, float, float] = (-0.6, -0.35, -0.95)
    """Box minimum corner (m); the default holds the rest-pose Anny body and its garments."""
    hi: tuple[float, float, float] = (0.6, 0.35, 0.95)
    """Box maximum corner (m)."""
    chunk: int = 131072
    """Points per network evaluation (memory bound: ~chunk x width floats per layer)."""

    def __post_init__(self) -> None:
        if self.resolution < 2 or any(h <= l for l, h in zip(self.lo, self.hi)) or self.chunk < 1:
            raise ValueError("GridConfig: resolution >= 2, hi > lo on every axis and chunk >= 1")

    @property
    def spacing(self) -> float:
        """Distance (m) between neighbouring samples."""
        return max(h - l for l, h in zip(self.lo, self.hi)) / (self.resolution - 1)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Points per axis (X, Y, Z)."""
        h = self.spacing
        return tuple(max(2, math.ceil((hi - lo) / h - 1e-6) + 1) for lo, hi in zip(self.lo, self.hi))

    def points(self, index: torch.Tensor) -> torch.Tensor:
        """Positions (P, 3) float32 of linear grid indices (P,)."""
        return lattice_points(torch.tensor(self.lo, device=index.device), self.spacing, self.shape, index)


def lattice_points(lo: torch.Tensor, h: float, shape: tuple[int, ...], index: torch.Tensor) -> torch.Tensor:
    """Positions (P, 3) of linear indices (P,) of the (X, Y, Z) lattice with spacing h (m) from lo (3,)."""
    _, y, z = shape
    ijk = torch.stack([index // (y * z), (index // z) % y, index % z], -1).float()
    return lo + ijk * h


def evaluate(field: Field, grid: GridConfig, device: torch.device | str = "cpu",
             index: torch.Tensor | None = None) -> torch.Tensor:
    """Field values at grid points, without autograd: (X, Y, Z) for the whole grid, or (P,) at
    the linear indices ``index`` (P,)."""
    n = math.prod(grid.shape)
    idx = torch.arange(n, device=device) if index is None else index.to(device)
    out = torch.empty(len(idx), device=device)
    with torch.no_grad():
        for start in range(0, len(idx), grid.chunk):
            part = idx[start:start + grid.chunk]
            out[start:start + len(part)] = field(grid.points(part)).float()
    return out.view(grid.shape) if index is None else out


def gradients(field: Field, points: torch.Tensor, chunk: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Values (P,) and spatial gradients (P, 3) of a field at points (P, 3), in chunks."""
    values, grads = [], []
    for start in range(0, len(points), chunk):
        x = points[start:start + chunk].detach().requires_grad_(True)
        with torch.enable_grad():
            v = field(x).float()
            (g,) = torch.autograd.grad(v.sum(), x)
        values.append(v.detach())
        grads.append(g.detach())
    if not values:
        return points.new_zeros(0), points.new_zeros((0, 3))
    return torch.cat(values), torch.cat(grads)
