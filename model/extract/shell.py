"""Open sheets from unsigned distance fields through a closed offset shell.

MeshUDF (`udf.py`) reads which side of the surface each grid corner lies on from the field's
gradients. A learned UDF's gradients are unreliable within about a voxel of its zero set: on the
main job's model at 128^3, 12-22% of the corners 0.2-1 voxel from the training drape got the
wrong side, a quarter of the cubes the drape crosses made no face, and the extracted T-shirt had
123 boundary loops where it has 4 openings (README, "Garments that come out whole").

The level set {u = eps} needs no gradients: marching cubes on u - eps is ordinary signed
extraction, and for eps about one voxel it is a closed shell around the sheet (thinner shells
pinch between grid planes: at 0.4 voxel the T-shirt's shell broke into terraces). The shell has
two layers, one each side of the sheet, joined round the openings. An outward direction field
(for a garment: away from the body it is worn on) tells them apart: the outer layer's normals,
which point to larger u, agree with it. That layer moved back by eps along its normals is the
sheet; the openings are where the outer layer ends, half way round the shell's rim.

    shell = offset_shell(u, grid, eps)               # closed, normals to larger u
    v, f = outer_sheet(shell, outward, eps)          # the open garment

Costs one grid of field values (banded, as the other extractors) and one outward evaluation per
shell face: no field gradients at all.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch

from core.mesh import face_edges
from model.extract.marching import marching_cubes
from model.extract.meshops import compact, drop_degenerate

Outward = Callable[[np.ndarray], np.ndarray]
"""Points (P, 3) m -> directions (P, 3) pointing to the outside of the sheet (any length)."""


def offset_shell(u: torch.Tensor, lo, h: float, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed level set {u = eps} of grid values u (X, Y, Z) at lo + ijk h: vertices (V, 3)
    float64 m and faces (F, 3), normals pointing to larger u (away from the sheet)."""
    v, f = marching_cubes(u, lo, h, eps)
    v, f = v.cpu().numpy().astype(np.float64), f.cpu().numpy()
    return compact(v, drop_degenerate(v, f))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of a mesh."""
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def layer_scores(shell: tuple[np.ndarray, np.ndarray], outward: Outward, rounds: int = 0) -> np.ndarray:
    """(F,) how much each shell face's unit normal agrees with the unit `outward` at its centroid
    (in [-1, 1]; > 0 on the outer layer), averaged `rounds` times with the faces that share its
    edges. The two layers meet only round the openings, so averaging keeps each layer's sign and
    overrules the faces where the sheet turns across the outward direction (a skirt drawn in
    between the legs: there the normal is sideways and the raw sign flips face by face)."""
    v, f = shell
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = np.asarray(outward(v[f].mean(1)), np.float64)
    score = (n * out).sum(1) / np.maximum(np.linalg.norm(n, axis=1) * np.linalg.norm(out, axis=1), 1e-20)
    if rounds <= 0:
        return score
    pairs = _edge_face_pairs(f)
    degree = np.bincount(pairs.ravel(), minlength=len(f)) + 1.0
    a, b = pairs[:, 0], pairs[:, 1]
    for _ in range(rounds):
        score = (score + np.bincount(a, score[b], len(f)) + np.bincount(b, score[a], len(f))) / degree
    return score


def _edge_face_pairs(faces: np.ndarray) -> np.ndarray:
    """(P, 2) pairs of faces that share an edge (consecutive faces on each sorted edge)."""
    e = np.sort(face_edges(faces), axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, owner = e[order], owner[order]
    same = (e[1:] == e[:-1]).all(1)
    return np.stack([owner[:-1][same], owner[1:][same]], 1)


def outer_sheet(shell: tuple[np.ndarray, np.ndarray], outward: Outward, eps: float,
                field: Callable[[torch.Tensor], torch.Tensor] | None = None, samples: int = 5,
                device: torch.device | str = "cpu", smoothing: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The sheet inside an offset shell: the shell's faces whose normal agrees with `outward` at
    their centroid (`layer_scores`, averaged over `smoothing` rounds of neighbours), each vertex
    moved along the whole shell's vertex normal n down to the sheet.
    With the field, to the lowest of `samples` values of u on the segment v - t n, t in [0, 2 eps]
    (refined by a parabola through it and its neighbours; 5 samples gave the demo's garments the
    F-scores of 9 at 128^3 and 256^3, within 0.004): a learned UDF's eps level set is not
    exactly eps from its zero set; without, by eps (exact for a true distance field).
    Returns vertices (V, 3) float64, faces (F, 3)."""
    v, f = shell
    if len(f) == 0:
        return v, f
    keep = layer_scores(shell, outward, smoothing) > 0
    normals = vertex_normals(v, f)
    used = np.unique(f[keep])
    depth = np.full(len(v), eps)
    if field is not None and len(used):
        depth[used] = valley_depth(field, v[used], normals[used], eps, samples, device)
    return compact(v - depth[:, None] * normals, f[keep])


def valley_depth(field: Callable[[torch.Tensor], torch.Tensor], points: np.ndarray, normals: np.ndarray,
                 eps: float, samples: int = 5, device: torch.device | str = "cpu", chunk: int = 131072) -> np.ndarray:
    """(P,) distance t in [0, 2 eps] along -normals from points (P, 3) to the minimum of the field."""
    t = np.linspace(0.0, 2 * eps, samples)
    q = (points[:, None, :] - t[None, :, None] * normals[:, None, :]).reshape(-1, 3)
    x = torch.as_tensor(q, dtype=torch.float32, device=device)
    with torch.no_grad():
        u = torch.cat([field(x[s:s + chunk]).float() for s in range(0, len(x), chunk)]).cpu().numpy()
    u = u.reshape(len(points), samples)
    k = np.clip(u.argmin(1), 1, samples - 2)
    rows = np.arange(len(points))
    a, b, c = u[rows, k - 1], u[rows, k], u[rows, k + 1]
    curvature = a - 2 * b + c
    shift = np.where(curvature > 1e-12, 0.5 * (a - c) / np.maximum(curvature, 1e-12), 0.0)
    return t[k] + np.clip(shift, -1.0, 1.0) * (t[1] - t[0])


def away_from_mass(occupancy: Callable[[torch.Tensor], torch.Tensor], lo, hi, spacing: float = 0.03,
                   sigma: float = 0.06, device: torch.device | str = "cpu") -> Outward:
    """An outward field for a sheet worn round a solid (a garment on its body): the direction in
    which the solid's occupancy, blurred by a Gaussian of `sigma` m, falls fastest.

    Away from the nearest surface point (the body SDF's gradient) is the wrong side where the
    nearest point is across a gap: in front of the gap between the legs it points sideways, and a
    skirt's front tore there. Away from the blurred mass sees both legs and points forwards.
    occupancy: points (P, 3) m -> (P,) in [0, 1] (1 inside), sampled on a grid of `spacing` m
    over the box lo..hi (a margin of 3 sigma is added; 3 cm, half the blur, gave the demo's
    garments the same meshes as 2 cm in a third of the time, 0.3 s against 1.0 s on the CPU)."""
    lo_t = torch.tensor(lo, dtype=torch.float32) - 3 * sigma
    hi_t = torch.tensor(hi, dtype=torch.float32) + 3 * sigma
    n = [math.ceil((b - a) / spacing) + 1 for a, b in zip(lo_t.tolist(), hi_t.tolist())]
    axes = [lo_t[i] + spacing * torch.arange(n[i], dtype=torch.float32) for i in range(3)]
    pts = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    with torch.no_grad():
        occ = torch.cat([occupancy(pts[s:s + 131072].to(device)).float().cpu() for s in range(0, len(pts), 131072)])
    occ = occ.reshape(1, 1, *n)
    r = int(3 * sigma / spacing)
    k = torch.exp(-0.5 * (spacing * torch.arange(-r, r + 1, dtype=torch.float32) / sigma) ** 2)
    k = k / k.sum()
    for axis in range(3):  # separable blur, zero outside the box (no mass there)
        shape = [1, 1, 1, 1, 1]
        shape[2 + axis] = len(k)
        occ = torch.nn.functional.conv3d(occ, k.reshape(shape), padding=[r if a == axis else 0 for a in range(3)])
    grad = torch.stack(torch.gradient(occ[0, 0], spacing=spacing), 0)  # (3, X, Y, Z)

    def outward(points: np.ndarray) -> np.ndarray:
        p = torch.as_tensor(points, dtype=torch.float32)
        # grid_sample's coordinates run (z, y, x) in [-1, 1] over the (D=X, H=Y, W=Z) volume
        u = 2 * (p - lo_t) / (spacing * (torch.tensor(n, dtype=torch.float32) - 1)) - 1
        coords = u.flip(-1).reshape(1, 1, 1, -1, 3)
        g = torch.nn.functional.grid_sample(grad[None], coords, align_corners=True)[0, :, 0, 0].T
        return (-g).numpy().astype(np.float64)

    return outward
