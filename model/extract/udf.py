"""Open meshes from unsigned distance fields, MeshUDF-style (Guillard et al. 2022).

An unsigned field has no sign change for marching cubes to find, but its gradient flips across
the surface. Per cube:

1. Take the corner farthest from the surface as the reference (its gradient is the most
   reliable: gradients of a learned UDF degrade near its zero set).
2. A corner whose gradient points against the reference's (dot < 0) lies across the surface:
   give it the pseudo-sign -1, the others +1.
3. Run marching cubes on the cube with those signs; a crossing on edge (a, b) sits at
   t = u_a / (u_a + u_b) (where u falls to zero under the linear model).
4. Neighbouring cubes may disagree about a shared edge, and gradient flips also happen away
   from any surface (beyond a garment's hem, at medial sheets between surfaces), so faces whose
   centroid is farther than a fraction of a voxel from the zero set are dropped.

Only cubes with a corner within ``active_voxels`` voxels of the surface are processed, and the
gradients are computed only at their corners (a narrow band), in chunks, on the field's device.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from model.extract.band import evaluate_banded
from model.extract.grid import Field, GridConfig, evaluate, gradients
from model.extract.marching import edge_endpoints, edge_vertices, triangulate_cases
from model.extract.meshops import compact, drop_degenerate, drop_small_components
from model.extract.shell import Outward, offset_shell, outer_sheet
from model.extract.tables import CORNERS


@dataclass(frozen=True, kw_only=True)
class UDFExtractConfig:
    """Settings of ``extract_udf``."""

    active_voxels: float = 1.0
    """A cube is processed if its smallest corner distance is below this many voxel sizes."""
    face_voxels: float = 0.35
    """Faces whose centroid distance exceeds this many voxel sizes are dropped (the paper's
    'distance > 1/N' rule in units of the voxel)."""
    min_component_fraction: float = 0.01
    """Drop components with fewer faces than this fraction of the largest (0 keeps all)."""
    band_coarse: int = 4
    """Narrow-band evaluation (`model.extract.band`): a first pass this many times coarser, then
    full resolution only near the surface. 1: evaluate every grid point (dense)."""
    shell_voxels: float = 1.0
    """With an outward field (`extract_udf(..., outward=...)`): the offset shell's distance from the
    sheet, in voxels (`model.extract.shell`; below ~0.8 the shell pinches between grid planes)."""
    shell_smoothing_m: float = 0.047
    """How far (m) the shell faces' outer-layer scores are averaged over their neighbours
    (`shell.layer_scores`: (this / voxel)^2 rounds, a diffusion's reach; 10 rounds at 128^3 on
    the demo's 1.9 m box, where 0 left the skirt 2 and the dress 8 holes between the legs and 10
    none)."""


def _active_cubes(u: torch.Tensor, threshold: float) -> torch.Tensor:
    """(A, 3) origins of cubes whose smallest corner value is below threshold."""
    x, y, z = u.shape
    low = torch.full((x - 1, y - 1, z - 1), float("inf"), device=u.device)
    for cx, cy, cz in CORNERS.tolist():
        low = torch.minimum(low, u[cx:x - 1 + cx, cy:y - 1 + cy, cz:z - 1 + cz])
    return torch.nonzero(low < threshold)


def _pseudo_cases(cubes: torch.Tensor, shape, u_flat: torch.Tensor, grad_of) -> torch.Tensor:
    """Case masks (A,) from the gradient-agreement pseudo-signs of each cube's corners."""
    x, y, z = shape
    corners = torch.as_tensor(CORNERS, device=cubes.device)
    ijk = cubes[:, None, :] + corners[None]  # (A, 8, 3)
    lin = (ijk[..., 0] * y + ijk[..., 1]) * z + ijk[..., 2]
    u, g = u_flat[lin], grad_of(lin)  # (A, 8), (A, 8, 3)
    ref = u.argmax(1)
    g_ref = g[torch.arange(len(cubes), device=cubes.device), ref]
    flipped = (g * g_ref[:, None, :]).sum(-1) < 0
    weights = (1 << torch.arange(8, device=cubes.device))
    return (flipped.long() * weights).sum(1)


def extract_udf(field: Field, grid: GridConfig, cfg: UDFExtractConfig = UDFExtractConfig(),
                device: torch.device | str = "cpu", outward: Outward | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Open mesh of the zero set of an unsigned distance field.

    Args:
        field: points (P, 3) m -> unsigned distances (P,) m; must be differentiable in the points
            (MeshUDF's gradient votes; the shell needs no gradients).
        grid: the sampling box and resolution; device: where the field runs.
        outward: points (P, 3) numpy -> directions (P, 3) to the outside of the sheet (for a
            garment: away from its body). Given, the sheet comes from the closed offset shell
            (`model.extract.shell`), which leaves no holes where the field's gradients are poor;
            None: MeshUDF's gradient votes (a field with no notion of outside).
    Returns:
        vertices (V, 3) float32 m and faces (F, 3) int64 (orientation arbitrary per region for
        MeshUDF; outward for the shell).
    """
    h = grid.spacing
    shape = grid.shape
    # 1. Distances (no autograd; exact near the surface, coarse far from it), then the cubes near it.
    u = evaluate(field, grid, device) if cfg.band_coarse <= 1 else evaluate_banded(field, grid, device, cfg.band_coarse)[0]
    if outward is not None:
        eps = cfg.shell_voxels * h
        rounds = math.ceil((cfg.shell_smoothing_m / h) ** 2 - 1e-6)
        v, f = outer_sheet(offset_shell(u, grid.lo, h, eps), outward, eps, field, device=device, smoothing=rounds)
        v = v.astype(np.float32)
        return drop_small_components(*compact(v, drop_degenerate(v, f)), cfg.min_component_fraction)
    cubes = _active_cubes(u, cfg.active_voxels * h)
    empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64))
    if len(cubes) == 0:
        return empty
    # 2. Gradients at the corners of those cubes only.
    x, y, z = shape
    corners = torch.as_tensor(CORNERS, device=cubes.device)
    ijk = (cubes[:, None, :] + corners[None]).reshape(-1, 3)
    band = torch.unique((ijk[:, 0] * y + ijk[:, 1]) * z + ijk[:, 2])
    _, g_band = gradients(field, grid.points(band), grid.chunk)
    slot = torch.full((x * y * z,), -1, dtype=torch.int64, device=band.device)
    slot[band] = torch.arange(len(band), device=band.device)
    # 3. Pseudo-signed marching cubes, one vertex per crossed grid edge.
    u_flat = u.reshape(-1)
    cases = _pseudo_cases(cubes, shape, u_flat, lambda lin: g_band[slot[lin]])
    live = (cases != 0) & (cases != 255)
    if not bool(live.any()):
        return empty
    edges, _ = triangulate_cases(cubes[live], cases[live], shape)
    unique, inverse = torch.unique(edges.flatten(), return_inverse=True)
    a, b = edge_endpoints(unique, shape)
    t = (u_flat[a] / (u_flat[a] + u_flat[b]).clamp_min(1e-12)).clamp(0.0, 1.0)
    verts = edge_vertices(unique, shape, t, torch.tensor(grid.lo, device=t.device), h)
    faces = inverse.view(-1, 3)
    # 4. Keep faces whose centroid lies on the zero set (to a fraction of a voxel).
    centroid = verts[faces].mean(1)
    with torch.no_grad():
        d = torch.cat([field(centroid[s:s + grid.chunk]).float()
                       for s in range(0, len(centroid), grid.chunk)])
    faces = faces[d < cfg.face_voxels * h]
    v, f = verts.cpu().numpy(), faces.cpu().numpy()
    f = drop_degenerate(v, f)
    return drop_small_components(*compact(v, f), cfg.min_component_fraction)
