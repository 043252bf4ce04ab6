"""Training samples per body / garment / pose, as dicts of float32 (and uint8) numpy arrays laid
out as the shard records of `core.shards.schema` (one record each).

- `identity_sdf_samples`: SDF of a (mean-shape identity) body; sign by `SignConfig`.
- `clothing_udf_samples`: clipped UDF and its gradient of a (mean-shape) garment.
- `shape_pairs`: points on/near the mean body and garment and the same points on the shaped ones.
- `skinning_samples`: points near a body with the skinning weights of their closest body point.
- `pose_samples`: canonical <-> posed correspondences (x^c, x^p) of body and garment, and UDF query
  points around the posed clothed surface.
Every function takes an explicit numpy Generator; device/backend/threads go to the mesh queries.
With ``on_device`` the SDF/UDF query points are drawn on the query device (`device_mix`, seeded
from the Generator) and stay there through the queries: one transfer of the finished sample.
"""
from __future__ import annotations

import numpy as np
import torch

from core.mesh import face_normals, sample_surface, surface_points

from . import device_mix, trigeom
from .config import BODY_NEAR, PoseSampleConfig, SdfMix, ShapePairConfig, SignConfig, SkinningSampleConfig, UdfMix
from .mixes import QueryPoints, mix_points
from .query import MeshQuery
from .sdf import SignedDistanceField
from .udf import UnsignedDistanceField

F32 = np.float32


def _np(t) -> np.ndarray:
    return t.detach().cpu().numpy()


def _np32(t: torch.Tensor) -> np.ndarray:
    """float32 on the host (narrowed on the device: half the transfer)."""
    return _np(t.float() if t.is_floating_point() else t)


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(1 << 62))


def identity_sdf_samples(vertices: np.ndarray, faces: np.ndarray, rng: np.random.Generator, mix: SdfMix = SdfMix(),
                         *, sign: SignConfig = SignConfig(), face_weights: np.ndarray | None = None,
                         on_device: bool = False, **query_kw) -> dict[str, np.ndarray]:
    """SDF samples of a closed body mesh (V, 3) / (F, 3) (the skin shell): points (N, 3),
    sdf (N,) (m, negative inside), gradient (N, 3) unit, group (N,) uint8 (see mixes)."""
    if on_device:
        dq = device_mix.mix_points_on_device(vertices, faces, mix, _seed(rng), query_kw.get("device", "cpu"),
                                             face_weights)
        res = SignedDistanceField(vertices, faces, sign=sign, **query_kw)(dq.points)
        sdf = torch.where(dq.group == 0, 0.0, res.sdf)  # surface samples: exactly on the surface
        return {"points": _np32(dq.points), "sdf": _np32(sdf), "gradient": _np32(res.gradient),
                "group": _np(dq.group)}
    qp = mix_points(vertices, faces, mix, rng, face_weights)
    res = SignedDistanceField(vertices, faces, sign=sign, **query_kw)(qp.points)
    sdf = _np(res.sdf)
    sdf[qp.group == 0] = 0.0  # surface samples: exactly on the surface
    return {"points": qp.points.astype(F32), "sdf": sdf.astype(F32), "gradient": _np(res.gradient).astype(F32),
            "group": qp.group}


def clothing_udf_samples(vertices: np.ndarray, faces: np.ndarray, rng: np.random.Generator, mix: UdfMix = UdfMix(),
                         *, body: tuple[np.ndarray, np.ndarray] | None = None, on_device: bool = False,
                         **query_kw) -> dict[str, np.ndarray]:
    """UDF samples of a garment mesh: points (N, 3), udf (N,) in [0, clip] (m), gradient (N, 3)
    unit (for surface points, udf 0, the gradient is undefined: the sampled triangle's normal is
    stored, see udf.py), group (N,) uint8. With `body` (vertices (V, 3), faces) the garment is
    worn on: mix.body_near_count points around its skin (group BODY_NEAR) and uniform points
    over the body's padded box too."""
    box = None
    if body is not None:
        bv = np.asarray(body[0], np.float64)
        box = (bv.min(0) - mix.bbox_padding, bv.max(0) + mix.bbox_padding)
    if on_device:
        return _clothing_udf_on_device(vertices, faces, _seed(rng), mix, body, box, query_kw)
    qp = mix_points(vertices, faces, mix, rng, box=box)
    if body is not None and mix.body_near_count:
        face, bary = sample_surface(body[0], body[1], mix.body_near_count, rng)
        near = surface_points(body[0], body[1], face, bary) + rng.standard_normal((len(face), 3)) * mix.body_near_sigma
        qp = QueryPoints(points=np.concatenate([qp.points, near]),
                         group=np.concatenate([qp.group, np.full(len(near), BODY_NEAR, np.uint8)]),
                         face=np.concatenate([qp.face, np.full(len(near), -1, np.int64)]),
                         bary=np.concatenate([qp.bary, np.zeros((len(near), 3))]))
    udf = np.zeros(len(qp.points))
    grad = np.zeros((len(qp.points), 3))
    on = qp.group == 0
    grad[on] = face_normals(vertices, np.asarray(faces, np.int64)[qp.face[on]])[0]  # no query needed on the surface
    if (~on).any():
        res = UnsignedDistanceField(vertices, faces, clip=mix.clip, **query_kw)(qp.points[~on])
        udf[~on], grad[~on] = _np(res.udf), _np(res.gradient)
    return {"points": qp.points.astype(F32), "udf": udf.astype(F32), "gradient": grad.astype(F32), "group": qp.group}


def _clothing_udf_on_device(vertices, faces, seed: int, mix: UdfMix, body, box, query_kw: dict) -> dict[str, np.ndarray]:
    """`clothing_udf_samples` with its points drawn and queried on the query device."""
    device = query_kw.get("device", "cpu")
    dq = device_mix.mix_points_on_device(vertices, faces, mix, seed, device, box=box)
    points, group, face = dq.points, dq.group, dq.face
    if body is not None and mix.body_near_count:
        bv, bf = trigeom.as_tensor(body[0], points.device), trigeom.as_tensor(body[1], points.device, torch.int64)
        near = device_mix.near_surface_points(bv, bf, mix.body_near_count, mix.body_near_sigma, seed, stream=10)
        points = torch.cat([points, near])
        group = torch.cat([group, torch.full((len(near),), BODY_NEAR, dtype=torch.uint8, device=points.device)])
        face = torch.cat([face, torch.full((len(near),), -1, dtype=torch.int64, device=points.device)])
    # surface points need no query: udf 0 and their triangle's normal
    on = group == 0
    normals, _ = trigeom.face_normals(trigeom.as_tensor(vertices, points.device),
                                      trigeom.as_tensor(faces, points.device, torch.int64))
    udf = torch.zeros(len(points), dtype=torch.float64, device=points.device)
    grad = normals[face.clamp_min(0)]
    res = UnsignedDistanceField(vertices, faces, clip=mix.clip, **query_kw)(points[~on])
    udf[~on], grad[~on] = res.udf, res.gradient
    return {"points": _np32(points), "udf": _np32(udf), "gradient": _np32(grad), "group": _np(group)}


def shape_pairs(mean_body: np.ndarray, shaped_body: np.ndarray, body_faces: np.ndarray, rng: np.random.Generator,
                cfg: ShapePairConfig = ShapePairConfig(), *, garment_mean: np.ndarray | None = None,
                garment_shaped: np.ndarray | None = None, garment_faces: np.ndarray | None = None) -> dict:
    """Shape correspondences: mean (N, 3) points on/near the mean body (V, 3) and garment, shaped
    (N, 3) the same points on the shaped body (V, 3, same topology, aligned) and garment (the
    canon.shape_transfer correspondence), part (N,) uint8 (0 body surface, 1 near body, 2 garment)."""
    from pipeline.canon.shape_transfer import local_frames

    n_s, n_n = cfg.body_surface_count, cfg.body_near_count
    mean, shaped, part = [], [], []
    if n_s + n_n:  # zero counts: a garment-only record (the body's own record has the body)
        face, bary = sample_surface(mean_body, body_faces, n_s + n_n, rng)
        foot_m, frame_m = local_frames(mean_body, body_faces, face, bary)
        foot_s, frame_s = local_frames(shaped_body, body_faces, face, bary)
        local = np.zeros((n_s + n_n, 3))
        local[n_s:] = rng.standard_normal((n_n, 3)) * cfg.near_sigma
        mean.append(foot_m + np.einsum("nkd,nk->nd", frame_m, local))
        shaped.append(foot_s + np.einsum("nkd,nk->nd", frame_s, local))
        part.append(np.repeat(np.array([0, 1], np.uint8), [n_s, n_n]))
    if garment_mean is not None and cfg.garment_surface_count:
        gface, gbary = sample_surface(garment_mean, garment_faces, cfg.garment_surface_count, rng)
        mean.append(surface_points(garment_mean, garment_faces, gface, gbary))
        shaped.append(surface_points(garment_shaped, garment_faces, gface, gbary))
        part.append(np.full(cfg.garment_surface_count, 2, np.uint8))
    if not mean:
        raise ValueError("shape_pairs: no points asked for (body counts 0 and no garment)")
    return {"mean": np.concatenate(mean).astype(F32), "shaped": np.concatenate(shaped).astype(F32),
            "part": np.concatenate(part)}


def skinning_samples(vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray, rng: np.random.Generator,
                     cfg: SkinningSampleConfig = SkinningSampleConfig(), *, garment_vertices: np.ndarray | None = None,
                     garment_faces: np.ndarray | None = None, garment_weights: np.ndarray | None = None,
                     **query_kw) -> dict[str, np.ndarray]:
    """Skinning samples around a rest body (V, 3) / (F, 3) with vertex weights (V, J): points
    (N, 3), weights (N, J) rows summing to 1 (those of the closest body surface point; on the
    garment, its transferred weights), group (N,) uint8 (0 body surface, 1 + k near sigma k,
    254 garment)."""
    points, out_w, group = [], [], []
    if cfg.surface_count + sum(cfg.near_counts):  # zero counts: a garment-only record
        mix = SdfMix(surface_count=cfg.surface_count, near_counts=cfg.near_counts, near_sigmas=cfg.near_sigmas,
                     uniform_count=0)
        qp = mix_points(vertices, faces, mix, rng)
        c = MeshQuery(vertices, faces, **query_kw).closest(qp.points)
        corners = np.asarray(faces, np.int64)[_np(c.face)]
        points.append(qp.points)
        out_w.append(np.einsum("nc,ncj->nj", _np(c.bary), np.asarray(weights, np.float64)[corners]))
        group.append(qp.group)
    if garment_vertices is not None and cfg.garment_count:
        gface, gbary = sample_surface(garment_vertices, garment_faces, cfg.garment_count, rng)
        gc = np.asarray(garment_faces, np.int64)[gface]
        points.append(surface_points(garment_vertices, garment_faces, gface, gbary))
        out_w.append(np.einsum("nc,ncj->nj", gbary, np.asarray(garment_weights, np.float64)[gc]))
        group.append(np.full(cfg.garment_count, 254, np.uint8))
    if not points:
        raise ValueError("skinning_samples: no points asked for (body counts 0 and no garment)")
    w = np.concatenate(out_w)
    w /= w.sum(1, keepdims=True)
    return {"points": np.concatenate(points).astype(F32), "weights": w.astype(F32), "group": np.concatenate(group)}


def pose_samples(canonical_body: np.ndarray, posed_body: np.ndarray, body_faces: np.ndarray,
                 rng: np.random.Generator, cfg: PoseSampleConfig = PoseSampleConfig(), *,
                 garment_canonical: np.ndarray | None = None, garment_posed: np.ndarray | None = None,
                 garment_faces: np.ndarray | None = None, mean_body: np.ndarray | None = None,
                 garment_mean: np.ndarray | None = None, garment_unposed: np.ndarray | None = None,
                 on_device: bool = False, **query_kw) -> dict[str, np.ndarray]:
    """Pose correspondences: canonical (N, 3) x^c on the canonical body-with-shape and garment,
    posed (N, 3) x^p the same material points posed, mean (N, 3) the same points at the mean
    shape (on mean_body (V, 3) / garment_mean (M, 3), same topologies; canonical if not given),
    unposed (N, 3) the same points of the posed drape unposed by reverse LBS (garment_unposed
    (M, 3); body points and, without it, garment points: canonical), part (N,) uint8 (0 body,
    1 garment); and query (M, 3) posed-space points with query_udf
    (M,) (clipped) and query_gradient (M, 3) of the posed surface, query_group (M,) uint8."""
    face, bary = sample_surface(canonical_body, body_faces, cfg.body_surface_count, rng)
    canon = [surface_points(canonical_body, body_faces, face, bary)]
    posed = [surface_points(posed_body, body_faces, face, bary)]
    mean = [surface_points(canonical_body if mean_body is None else mean_body, body_faces, face, bary)]
    unposed = [canon[0]]
    part = [np.zeros(len(face), np.uint8)]
    surf_v, surf_f = np.asarray(posed_body, np.float64), np.asarray(body_faces, np.int64)
    if garment_canonical is not None:
        gface, gbary = sample_surface(garment_canonical, garment_faces, cfg.garment_surface_count, rng)
        canon.append(surface_points(garment_canonical, garment_faces, gface, gbary))
        posed.append(surface_points(garment_posed, garment_faces, gface, gbary))
        mean.append(surface_points(garment_canonical if garment_mean is None else garment_mean, garment_faces,
                                    gface, gbary))
        unposed.append(surface_points(garment_canonical if garment_unposed is None else garment_unposed,
                                      garment_faces, gface, gbary))
        part.append(np.ones(len(gface), np.uint8))
        gv, gf = np.asarray(garment_posed, np.float64), np.asarray(garment_faces, np.int64)
        if cfg.query_surface == "garment":
            surf_v, surf_f = gv, gf
        else:
            surf_v, surf_f = np.concatenate([surf_v, gv]), np.concatenate([surf_f, gf + len(surf_v)])
    udf = clothing_udf_samples(surf_v, surf_f, rng, cfg.query_mix, on_device=on_device, **query_kw)
    return {"canonical": np.concatenate(canon).astype(F32), "posed": np.concatenate(posed).astype(F32),
            "mean": np.concatenate(mean).astype(F32), "unposed": np.concatenate(unposed).astype(F32),
            "part": np.concatenate(part), "query": udf["points"], "query_udf": udf["udf"],
            "query_gradient": udf["gradient"], "query_group": udf["group"]}
