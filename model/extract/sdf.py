"""Closed meshes from signed distance fields: grid evaluation, then marching cubes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from model.extract.band import evaluate_banded
from model.extract.grid import Field, GridConfig, evaluate
from model.extract.marching import marching_cubes
from model.extract.meshops import compact, drop_degenerate, drop_small_components


@dataclass(frozen=True, kw_only=True)
class SDFExtractConfig:
    """Settings of ``extract_sdf``."""

    level: float = 0.0
    """Iso-value (m); the surface is {f = level}."""
    min_component_fraction: float = 0.01
    """Drop components with fewer faces than this fraction of the largest (0 keeps all)."""
    band_coarse: int = 4
    """Narrow-band evaluation (`model.extract.band`): a first pass this many times coarser, then
    full resolution only near the surface. 1: evaluate every grid point (dense)."""


def extract_sdf(field: Field, grid: GridConfig, cfg: SDFExtractConfig = SDFExtractConfig(),
                device: torch.device | str = "cpu") -> tuple[np.ndarray, np.ndarray]:
    """Mesh of the zero set of a signed field (negative inside).

    Args:
        field: points (P, 3) m -> signed distances (P,) m (evaluated without autograd).
        grid: the sampling box and resolution; device: where the field runs.
    Returns:
        vertices (V, 3) float32 m and faces (F, 3) int64, normals pointing outwards.
    """
    # 1. Sample the field (near the surface only, by default); 2. marching cubes on the same device; 3. clean up on the host.
    values = evaluate(field, grid, device) if cfg.band_coarse <= 1 else evaluate_banded(field, grid, device, cfg.band_coarse)[0]
    verts, faces = marching_cubes(values, grid.lo, grid.spacing, cfg.level)
    v, f = verts.cpu().numpy(), faces.cpu().numpy()
    f = drop_degenerate(v, f)
    return drop_small_components(*compact(v, f), cfg.min_component_fraction)
