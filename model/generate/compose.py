"""Clothed bodies from codes: canonical meshes extracted from the implicit fields (body from the
identity SDF, garment from the clothing UDF, separately), then their vertices carried to any
shape and pose by the deformation fields (``FourSpaceModel.deform``), then the collision fix
(garment vertices inside the body pushed out)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from model.extract.grid import GridConfig
from model.extract.sdf import SDFExtractConfig, extract_sdf
from model.extract.shell import away_from_mass
from model.extract.udf import UDFExtractConfig, extract_udf
from model.nets.model import FourSpaceModel

Mesh = tuple[np.ndarray, np.ndarray]


@dataclass
class ClothedBody:
    """One generated sample: meshes (vertices (V, 3) m, faces (F, 3)) and the parameters."""

    body: Mesh
    garment: Mesh
    z_i: torch.Tensor
    z_c: torch.Tensor
    beta_s: np.ndarray
    theta: np.ndarray | None
    pushed_out: int = 0  # garment vertices the collision fix moved out of the body


def union_meshes(meshes: list[Mesh]) -> Mesh:
    """One mesh (V, 3), (F, 3) of several (empty ones skipped)."""
    meshes = [m for m in meshes if len(m[1])]
    if not meshes:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64)
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes])
    return (np.concatenate([v for v, _ in meshes]),
            np.concatenate([np.asarray(f) + o for (_, f), o in zip(meshes, offsets)]))


def body_mesh(model: FourSpaceModel, z_i: torch.Tensor, grid: GridConfig,
              cfg: SDFExtractConfig = SDFExtractConfig()) -> Mesh:
    """Canonical body of identity code z_i (1, Di): marching cubes of f_i."""
    z = z_i.to(model.device)
    return extract_sdf(lambda p: model.body_sdf(p[None], z)[0], grid, cfg, model.device)


def garment_mesh(model: FourSpaceModel, z_c: torch.Tensor, grid: GridConfig, z_i: torch.Tensor | None = None,
                 cfg: UDFExtractConfig = UDFExtractConfig()) -> Mesh:
    """Canonical garment of clothing code z_c (1, Dc): the open sheet of f_c, told inside from
    outside by the body it is worn on (identity z_i (1, Di); None: the mean identity code)."""
    zc = z_c.to(model.device)
    zi = None if z_i is None else z_i.to(model.device)
    z_body = zi if zi is not None else model.identity_codes.codes.detach().mean(0, keepdim=True).to(model.device)
    outward = away_from_mass(lambda p: (model.body_sdf(p[None], z_body)[0] < 0).float(), grid.lo, grid.hi,
                             device=model.device)
    return extract_udf(lambda p: model.garment_udf(p[None], zc, zi)[0], grid, cfg, model.device, outward=outward)


def unified_mesh(model: FourSpaceModel, z_i: torch.Tensor, z_c: torch.Tensor, grid: GridConfig,
                 cfg: UDFExtractConfig = UDFExtractConfig()) -> Mesh:
    """The canonical clothed body as one surface: MeshUDF extraction of the unified field
    min(|f_i|, f_c) (the paper's single clothed-human field; body and garment meshes stay
    separate in `clothed_body`)."""
    zi, zc = z_i.to(model.device), z_c.to(model.device)
    return extract_udf(lambda p: model.unified_udf(p[None], zi, zc)[0], grid, cfg, model.device)


def deform_vertices(model: FourSpaceModel, vertices: np.ndarray, z_i: torch.Tensor, z_c: torch.Tensor,
                    beta_s: np.ndarray, theta: np.ndarray | None, rest_joints: np.ndarray | None,
                    chunk: int = 65536) -> np.ndarray:
    """Canonical vertices (V, 3) -> vertices (V, 3) at shape beta_s (6,) and pose theta (20, 3)
    (None: rest), with rest_joints (20, 3) of that shape."""
    dev = model.device
    args = [t.to(dev) for t in (z_i, z_c)]
    args.append(torch.as_tensor(beta_s, dtype=torch.float32, device=dev).reshape(1, 6))
    args.append(None if theta is None else torch.as_tensor(theta, dtype=torch.float32, device=dev).reshape(1, 20, 3))
    args.append(None if rest_joints is None else
                torch.as_tensor(rest_joints, dtype=torch.float32, device=dev).reshape(1, 20, 3))
    v = torch.as_tensor(vertices, dtype=torch.float32, device=dev)
    out = []
    with torch.no_grad():
        for s in range(0, len(v), chunk):
            out.append(model.deform(v[s:s + chunk][None], *args)["x_p"][0])
    return torch.cat(out).cpu().numpy() if out else np.zeros((0, 3), np.float32)


def clothed_body(model: FourSpaceModel, z_i: torch.Tensor, z_c: torch.Tensor, beta_s: np.ndarray,
                 theta: np.ndarray | None, rest_joints: np.ndarray | None, grid: GridConfig,
                 canonical: tuple[Mesh, Mesh] | None = None, margin: float = 0.003) -> ClothedBody:
    """Extract (or reuse ``canonical`` = (body, garment)) and deform both meshes; then the
    collision fix (`model.extract.collision.push_out`, `margin` m): garment vertices inside the
    deformed body are pushed out along its normal."""
    from model.extract.collision import push_out

    body, garment = canonical or (body_mesh(model, z_i, grid), garment_mesh(model, z_c, grid, z_i))
    (bv, bf), (gv, gf) = [(deform_vertices(model, m[0], z_i, z_c, beta_s, theta, rest_joints), m[1])
                          for m in (body, garment)]
    gv, moved = push_out(gv, bv, bf, margin)
    return ClothedBody(body=(bv, bf), garment=(gv.astype(np.float32), gf), z_i=z_i, z_c=z_c, beta_s=beta_s,
                       theta=theta, pushed_out=moved)
