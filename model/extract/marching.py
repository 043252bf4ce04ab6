"""Vectorised, table-driven marching cubes in torch (any device), for signed fields on a grid and
for per-cube pseudo-signs (the MeshUDF extractor).

Vertices are keyed by the global id of the grid edge they lie on, so a vertex shared by
neighbouring cubes is one vertex: the mesh is indexed and, for an SDF, watertight away from the
grid's border (see ``tables`` for the face rule that makes it so).
"""
from __future__ import annotations

import torch

from model.extract.tables import CORNERS, EDGE_AXIS, EDGE_ORIGIN, triangle_table


def _tables(device: torch.device):
    table, _ = triangle_table()
    return (torch.as_tensor(table, device=device), torch.as_tensor(CORNERS, device=device),
            torch.as_tensor(EDGE_ORIGIN, device=device), torch.as_tensor(EDGE_AXIS, device=device))


def cube_cases(inside: torch.Tensor) -> torch.Tensor:
    """(X-1, Y-1, Z-1) int64 case masks of a boolean grid inside (X, Y, Z)."""
    x, y, z = inside.shape
    case = torch.zeros((x - 1, y - 1, z - 1), dtype=torch.int64, device=inside.device)
    for c, (cx, cy, cz) in enumerate(CORNERS.tolist()):
        case |= inside[cx:x - 1 + cx, cy:y - 1 + cy, cz:z - 1 + cz].long() << c
    return case


def triangulate_cases(cubes: torch.Tensor, cases: torch.Tensor, shape: tuple[int, int, int]
                      ) -> tuple[torch.Tensor, torch.Tensor]:
    """Triangles of the given cubes as global edge ids.

    Args:
        cubes: (A, 3) int64 cube origins (grid indices); cases: (A,) int64 case masks.
        shape: the grid's point counts (X, Y, Z).
    Returns:
        edge ids (T, 3) int64 of the triangles (id = axis * X Y Z + linear index of the edge's
        first grid point) and the cube row (T,) each triangle came from.
    """
    table, _, e_origin, e_axis = _tables(cubes.device)
    # 1. Each cube's triangles from the table; drop the padding rows.
    local = table[cases]  # (A, Tmax, 3)
    valid = local[..., 0] >= 0
    rows = torch.nonzero(valid)[:, 0]
    local = local[valid]  # (T, 3)
    # 2. Local edge -> grid point of its origin -> global edge id.
    origin = cubes[rows][:, None, :] + e_origin[local]  # (T, 3, 3)
    x, y, z = shape
    linear = (origin[..., 0] * y + origin[..., 1]) * z + origin[..., 2]
    return e_axis[local] * (x * y * z) + linear, rows


def edge_vertices(edge_ids: torch.Tensor, shape: tuple[int, int, int], t: torch.Tensor,
                  origin: torch.Tensor, spacing: torch.Tensor) -> torch.Tensor:
    """Positions (E, 3) of vertices on global edges (E,) at fractions t (E,) along each edge."""
    x, y, z = shape
    axis = edge_ids // (x * y * z)
    linear = edge_ids % (x * y * z)
    ijk = torch.stack([linear // (y * z), (linear // z) % y, linear % z], -1).to(t.dtype)
    ijk = ijk + torch.nn.functional.one_hot(axis, 3).to(t.dtype) * t[:, None]
    return origin + ijk * spacing


def edge_endpoints(edge_ids: torch.Tensor, shape: tuple[int, int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Linear grid indices (E,), (E,) of the two end points of global edges (E,)."""
    x, y, z = shape
    axis = edge_ids // (x * y * z)
    first = edge_ids % (x * y * z)
    step = torch.tensor([y * z, z, 1], device=edge_ids.device)[axis]
    return first, first + step


def marching_cubes(values: torch.Tensor, origin, spacing, level: float = 0.0
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Iso-surface {values = level} of a scalar grid.

    Args:
        values: (X, Y, Z) samples of the field at origin + (i, j, k) * spacing.
        origin: (3,) position (m) of sample (0, 0, 0); spacing: scalar or (3,) (m).
        level: the iso-value; points with value < level are inside.
    Returns:
        vertices (V, 3) float32 and faces (F, 3) int64, normals pointing to larger values.
    """
    dev = values.device
    shape = tuple(values.shape)
    origin = torch.as_tensor(origin, dtype=torch.float32, device=dev)
    spacing = torch.as_tensor(spacing, dtype=torch.float32, device=dev).expand(3)
    # 1. Cube cases; only cubes the surface passes through.
    case = cube_cases(values < level)
    active = (case != 0) & (case != 255)
    cubes = torch.nonzero(active)
    if len(cubes) == 0:
        return torch.zeros((0, 3), device=dev), torch.zeros((0, 3), dtype=torch.int64, device=dev)
    edges, _ = triangulate_cases(cubes, case[active], shape)
    # 2. One vertex per distinct grid edge, placed by linear interpolation of the values.
    unique, inverse = torch.unique(edges.flatten(), return_inverse=True)
    flat = values.reshape(-1).float()
    a, b = edge_endpoints(unique, shape)
    va, vb = flat[a] - level, flat[b] - level
    t = (va / (va - vb)).clamp(0.0, 1.0)
    verts = edge_vertices(unique, shape, t, origin, spacing)
    return verts, inverse.view(-1, 3)
