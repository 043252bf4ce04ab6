"""Triangle geometry in torch (float64, any device): closest points on triangles, normals,
angle-weighted pseudonormals, local frames and area-weighted surface sampling.

Pure functions on flat tensors, batched over points; nothing here loops over vertices. The same
code runs on CPU and CUDA (the device of the inputs).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from model.body.mesh import closest_barycentrics  # noqa: F401  (one implementation, shared with the body model)

_TINY = 1e-300


def as_tensor(x, device=None, dtype=torch.float64) -> torch.Tensor:
    """x (numpy or torch) as a tensor of dtype on device (default: x's device, or CPU)."""
    if isinstance(x, torch.Tensor):
        return x.to(device=device or x.device, dtype=dtype)
    return torch.as_tensor(np.asarray(x), dtype=dtype, device=device)


def interpolate(values: torch.Tensor, faces: torch.Tensor, face: torch.Tensor,
                bary: torch.Tensor) -> torch.Tensor:
    """Barycentric interpolation (N, ...) of per-vertex values (V, ...) at (face (N,), bary (N, 3))."""
    corners = values[faces[face]]  # (N, 3, ...)
    shape = bary.shape + (1,) * (corners.dim() - 2)
    return (bary.to(corners.dtype).reshape(shape) * corners).sum(1)


def face_normals(vertices: torch.Tensor, faces: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit normals (F, 3) (right-hand rule on the corner order) and areas (F,) (m^2)."""
    tri = vertices[faces]
    cross = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = cross.norm(dim=-1)
    return cross / norm.clamp_min(_TINY)[:, None], 0.5 * norm


def corner_angles(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Interior angle (F, 3) at each corner of each triangle (rad), by atan2(|u x w|, u . w)
    (accurate for small and large angles alike)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    ab, bc, ca = b - a, c - b, a - c
    out = []
    for u, w in ((ab, -ca), (bc, -ab), (ca, -bc)):  # the two edges leaving each corner
        out.append(torch.atan2(torch.linalg.cross(u, w).norm(dim=-1), (u * w).sum(-1)))
    return torch.stack(out, dim=1)


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor,
                   face_n: torch.Tensor | None = None) -> torch.Tensor:
    """Angle-weighted unit vertex normals (V, 3); zero for vertices used by no face
    (face_n: the unit face normals, if already known)."""
    n = face_normals(vertices, faces)[0] if face_n is None else face_n
    ang = corner_angles(vertices, faces)
    out = torch.zeros_like(vertices)
    out.index_add_(0, faces.reshape(-1), (ang[..., None] * n[:, None, :]).reshape(-1, 3))
    return out / out.norm(dim=-1, keepdim=True).clamp_min(_TINY)


@dataclass
class PseudoNormals:
    """Angle-weighted pseudonormals of a closed mesh (Baerentzen & Aanaes 2005): the sign of
    (p - c) . n at the closest point c, with n the pseudonormal of the feature c lies on, is the
    inside/outside test of a closed, non-self-intersecting, consistently oriented mesh.

    face (F, 3) unit face normals; edge (F, 3, 3) normal of edge k = (corner k, corner k+1) of
    each face (sum of its two faces' normals; the face's own normal on a boundary edge); vertex
    (V, 3) angle-weighted vertex normals.
    """

    face: torch.Tensor
    edge: torch.Tensor
    vertex: torch.Tensor


def pseudonormals(vertices: torch.Tensor, faces: torch.Tensor) -> PseudoNormals:
    """Pseudonormals of mesh (V (V, 3), F (F, 3) int64) on their device."""
    fn, _ = face_normals(vertices, faces)
    nf = faces.shape[0]
    # 1. Half-edges (f, k) with undirected keys; matching keys pair a half-edge with its twin.
    a, b = faces, faces[:, [1, 2, 0]]
    key = (torch.minimum(a, b) * vertices.shape[0] + torch.maximum(a, b)).reshape(-1)
    order = torch.argsort(key, stable=True)
    sk = key[order]
    twin = torch.arange(3 * nf, device=faces.device)  # default: itself (boundary edge)
    same = sk[1:] == sk[:-1]
    i, j = order[:-1][same], order[1:][same]
    twin[i], twin[j] = j, i
    # 2. Edge normal = own face normal + twin's face normal (twin = self doubles it: same direction).
    own = fn.repeat_interleave(3, dim=0)
    edge = own + fn[twin // 3]
    edge = edge / edge.norm(dim=-1, keepdim=True).clamp_min(_TINY)
    return PseudoNormals(face=fn, edge=edge.reshape(nf, 3, 3), vertex=vertex_normals(vertices, faces, fn))


def feature_normals(pn: PseudoNormals, faces: torch.Tensor, face: torch.Tensor,
                    bary: torch.Tensor) -> torch.Tensor:
    """Pseudonormal (N, 3) of the feature each closest point (face (N,), bary (N, 3) from
    `closest_barycentrics`) lies on: a vertex (two zero coordinates), an edge (one zero), or the
    face interior."""
    zero = bary == 0
    nz = zero.sum(-1)
    out = pn.face[face]
    # Edge: the zero coordinate z is opposite edge k = z + 1 (mod 3) = (corner k, corner k+1).
    zi = torch.argmax(zero.to(torch.int8), dim=-1)
    k = (zi + 1) % 3
    out = torch.where((nz == 1)[:, None], pn.edge[face, k], out)
    # Vertex: the one non-zero coordinate.
    corner = torch.argmax(bary, dim=-1)
    vnorm = pn.vertex[faces[face, corner]]
    return torch.where((nz >= 2)[:, None], vnorm, out)


def triangle_frames(vertices: torch.Tensor, faces: torch.Tensor, face: torch.Tensor,
                    normal: torch.Tensor) -> torch.Tensor:
    """Orthonormal frames (N, 3, 3), rows (t1, t2, n): n the given unit normals (N, 3), t1 the
    triangle's first edge (corner 0 -> 1) projected onto the plane normal to n, t2 = n x t1.
    The frame follows the triangle rigidly, so offsets expressed in it can be re-applied on the
    same triangle of another mesh with the same topology."""
    tri = vertices[faces[face]]
    e = tri[:, 1] - tri[:, 0]
    t1 = e - (e * normal).sum(-1, keepdim=True) * normal
    t1 = t1 / t1.norm(dim=-1, keepdim=True).clamp_min(_TINY)
    t2 = torch.linalg.cross(normal, t1)
    return torch.stack([t1, t2, normal], dim=1)
