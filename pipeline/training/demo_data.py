"""Small real training data made here from the Anny body and sewing-pattern box meshes, for
tests and the model commands' demo data (`nabc model train --data demo`; CPU only: igl, anny, scipy).
It lives on the data side because it builds garments with the pattern programs.

Every stage of the contract in ``model.train.data`` is filled from real geometry:
identity SDFs of neutral-shape bodies with random faces (igl signed distance, fast winding
number sign, on the skin shell), clothing UDFs of box meshes placed 2 cm around the mean body,
shape pairs of body vertices, skinning weights of body and garment points, and pose
correspondences by LBS of the body and its garment at random shapes and poses.
Limits: the garments are box meshes (undraped panels, seams open) and posed garments follow the
body's LBS exactly (no simulated non-rigid motion), so the pose network learns ~zero here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from model.body import poses, spaces


@dataclass(frozen=True, kw_only=True)
class DemoDataConfig:
    """What the demo data holds."""

    identities: int = 2
    """Identities (random faces, neutral shape); identity 0 is the neutral face."""
    garments: tuple[str, ...] = ("tshirt", "skirt")
    """Garment types (pipeline.patterns designs) on the mean body."""
    shapes: int = 32
    """Random body shapes for the shape and pose stages (the shape field must generalise over
    a 6-D space: with 4 shapes an unseen one came out 50 cm off)."""
    poses_per_body: int = 4
    """Random poses per (identity, garment, shape) triple in the pose stage."""
    pose_scale: float = 0.4
    """Random poses are drawn in the joint-limit box shrunk by this factor."""
    sdf_points: int = 60000
    """SDF samples per identity."""
    udf_points: int = 60000
    """UDF samples per garment."""
    pose_points: int = 4000
    """Correspondences per posed sample (body and garment)."""
    seed: int = 0
    """Root seed of every random choice here."""


def _closest(points: np.ndarray, verts: np.ndarray, faces: np.ndarray):
    import igl

    d2, face, closest = igl.point_mesh_squared_distance(points, verts, faces)
    return np.sqrt(d2), face, closest


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _near_samples(rng, verts, faces, n: int, sigmas: tuple[float, ...], uniform: float,
                  lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Surface points jittered by each sigma (equal shares) plus a uniform share in the box."""
    from core.mesh import sample_surface, surface_points

    n_uni = int(n * uniform)
    per = (n - n_uni) // (len(sigmas) + 1)
    parts = [surface_points(verts, faces, *sample_surface(verts, faces, per, rng))]
    for s in sigmas:
        parts.append(surface_points(verts, faces, *sample_surface(verts, faces, per, rng)) + rng.normal(0, s, (per, 3)))
    parts.append(rng.uniform(lo, hi, (n - per * (len(sigmas) + 1), 3)))
    return np.concatenate(parts)


# Uniform samples cover the whole default extraction box (model.extract.grid.GridConfig):
# where no sample constrains a field, a network extrapolates, and an unconstrained UDF dips to
# zero somewhere and extracts as spurious sheets.
BOX_LO = np.array([-0.6, -0.35, -0.95])
BOX_HI = np.array([0.6, 0.35, 0.95])


def sdf_record(rng, verts: np.ndarray, shell: np.ndarray, n: int, index: int) -> dict:
    """An identity record: near-surface (sigmas 5 mm, 2 cm) and uniform SDF samples with the
    unit gradient of the true SDF."""
    import igl

    lo, hi = np.minimum(verts.min(0) - 0.1, BOX_LO), np.maximum(verts.max(0) + 0.1, BOX_HI)
    pts = _near_samples(rng, verts, shell, n, (0.005, 0.02), 0.1, lo, hi)
    s, _, closest = igl.signed_distance(pts, verts.astype(np.float64), shell,
                                        sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)[:3]
    grad = _unit(pts - closest) * np.sign(s)[:, None]
    # on the surface the offset vanishes: use the face normal there
    on = np.abs(s) < 1e-6
    if on.any():
        _, face, _ = _closest(pts[on], verts, shell)
        grad[on] = _unit(igl.per_face_normals(verts, shell, np.ones(3) / np.sqrt(3))[face])
    return {"object": np.int64(index), "points": pts.astype(np.float32),
            "sdf": s.astype(np.float32), "normals": grad.astype(np.float32)}


def udf_record(rng, verts: np.ndarray, faces: np.ndarray, n: int, index: int, clip: float = 0.1,
               body: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """A clothing record: surface, near (sigmas 3 mm, 1 cm, 10 cm) and uniform UDF samples, plus
    (with ``body``) a quarter of the points 0-6 cm around the body skin: that is where every
    other garment lies, and without them a shared network lets one garment's surface leak into
    another's code (measured: a skirt code also drew the t-shirt)."""
    from core.mesh import sample_surface, surface_points

    lo, hi = np.minimum(verts.min(0) - 0.15, BOX_LO), np.maximum(verts.max(0) + 0.15, BOX_HI)
    n_body = n // 4 if body is not None else 0
    pts = _near_samples(rng, verts, faces, n - n_body, (0.003, 0.01, 0.1), 0.1, lo, hi)
    if n_body:
        skin = surface_points(body[0], body[1], *sample_surface(body[0], body[1], n_body, rng))
        pts = np.concatenate([pts, skin + rng.normal(0, 0.03, (n_body, 3))])
    d, _, closest = _closest(pts, verts, faces)
    grad = np.where(d[:, None] > 1e-7, _unit(pts - closest), 0.0)
    return {"object": np.int64(index), "points": pts.astype(np.float32),
            "udf": np.minimum(d, clip).astype(np.float32), "grad": grad.astype(np.float32)}


def garment_mesh(kind: str, body_v: np.ndarray, body_f: np.ndarray, joints: np.ndarray):
    """A box mesh (vertices (V, 3), faces (F, 3)) of a garment type made to measure and placed
    2 cm around a body; the panels are not stitched (open seams)."""
    from core.mesh import largest_component_faces
    from model.body import measure
    from pipeline.patterns import build_box_mesh, build_pattern, design_from_dict, landmarks_from_joints

    shell = largest_component_faces(body_f)
    design = design_from_dict({"type": kind, **({"style": "aline"} if kind == "skirt" else {})})
    pattern = build_pattern(design, measure.measure(body_v, body_f, joints))
    box = build_box_mesh(pattern, body_v, shell, landmarks_from_joints(spaces.POSE_JOINTS, joints))
    return box.vertices.astype(np.float64), box.faces.astype(np.int64)


def _point_weights(points: np.ndarray, verts: np.ndarray, faces: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Skinning weights (N, 20) of points near a body: barycentric interpolation of the vertex
    weights at the closest skin point (model.body.skin_weights' rule, with igl's faster search)."""
    import igl

    _, face, closest = _closest(points, verts, faces)
    bary = igl.barycentric_coordinates(closest, *(verts[faces[face, k]] for k in range(3)))
    return np.einsum("nk,nkj->nj", bary, weights[faces[face]])


def _transfer(points: np.ndarray, mean_v: np.ndarray, shaped_v: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Move points near the mean body with the displacement of their closest body point."""
    import igl

    _, face, closest = _closest(points, mean_v, faces)
    bary = igl.barycentric_coordinates(closest, *(mean_v[faces[face, k]] for k in range(3)))
    disp = shaped_v - mean_v
    return points + np.einsum("nk,nkc->nc", bary, disp[faces[face]])


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().double().numpy()


def _pose_records(cfg: DemoDataConfig, rng, body, betas_i, shapes, canon, garments, udf_recs):
    """Posed clothed bodies: LBS of body vertices and garment points (weights of their closest
    body point) at random (shape, pose), with their canonical correspondences."""
    faces = np.asarray(body.shell_faces, np.int64)
    w_body = _np(body.skin_weights)
    w_garments = [_point_weights(gv, canon[0], faces, w_body) for gv, _ in garments]
    out = []
    for i, beta_i in enumerate(betas_i):
        for g, (gv, _) in enumerate(garments):
            w_g = w_garments[g]
            for p in range(cfg.poses_per_body):
                beta_s = shapes[(i + g + p) % len(shapes)]
                theta = poses.random_pose(rng, 1, cfg.pose_scale)
                res = body(beta_s[None], beta_i[None], theta)
                shaped_g = _transfer(gv, canon[i], _np(body.rest(beta_s[None], beta_i[None]).vertices[0]), faces)
                posed_g = _np(body_lbs(torch.as_tensor(shaped_g[None]), torch.as_tensor(w_g), res.transforms.double()))[0]
                nb = cfg.pose_points // 2
                vi = rng.choice(len(canon[i]), nb, replace=False)
                gi = rng.choice(len(gv), cfg.pose_points - nb, replace=len(gv) < cfg.pose_points - nb)
                near = udf_recs[g]["udf"] < 0.05
                ui = rng.choice(np.nonzero(near)[0], 2048)
                out.append({
                    "identity": np.int64(i), "garment": np.int64(g),
                    "beta_s": beta_s.astype(np.float32), "theta": theta[0].astype(np.float32),
                    "rest_joints": _np(res.rest_joints[0]).astype(np.float32),
                    "x_c": np.concatenate([canon[i][vi], gv[gi]]).astype(np.float32),
                    "x_p": np.concatenate([_np(res.vertices[0])[vi], posed_g[gi]]).astype(np.float32),
                    "garment_mask": np.arange(cfg.pose_points) >= nb,
                    "udf_points": udf_recs[g]["points"][ui], "udf": udf_recs[g]["udf"][ui],
                    "surface_p": posed_g.astype(np.float32)})
    return out


def body_lbs(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    from model.body import lbs

    return lbs.lbs(points, weights, transforms)


def make_demo_data(cfg: DemoDataConfig = DemoDataConfig(), body=None):
    """A ``MemoryData`` with every stage filled (see the module docstring); ~10-30 s on a CPU.

    Returns (data, meshes): meshes = {"identity/<k>": (V, F) canonical body of identity k,
    "garment/<name>": (V, F) box mesh} for evaluation and pictures.
    """
    from model.body import BodyModel
    from model.train.data import MemoryData

    body = BodyModel() if body is None else body
    rng = np.random.default_rng(cfg.seed)
    mean = np.full(6, spaces.MEAN_SHAPE_VALUE)
    # 1. Identities at the mean shape: identity 0 is neutral.
    betas_i = np.zeros((cfg.identities, len(spaces.IDENTITY_LABELS)))
    if cfg.identities > 1:
        betas_i[1:] = spaces.sample_identities(rng, cfg.identities - 1, scale=1.0)
    rest = body.rest(np.repeat(mean[None], cfg.identities, 0), betas_i)
    canon = [_np(v) for v in rest.vertices]
    shell = np.asarray(body.shell_faces, np.int64)
    recs = {"identity": [sdf_record(rng, canon[k], shell, cfg.sdf_points, k) for k in range(cfg.identities)]}
    meshes = {f"identity/{k}": (canon[k], shell) for k in range(cfg.identities)}
    # 2. Garments on the neutral mean body.
    joints0 = _np(rest.rest_joints[0])
    garments = [garment_mesh(kind, canon[0], np.asarray(body.faces), joints0) for kind in cfg.garments]
    recs["clothing"] = [udf_record(rng, gv, gf, cfg.udf_points, g, body=(canon[0], shell))
                        for g, (gv, gf) in enumerate(garments)]
    meshes.update({f"garment/{kind}": m for kind, m in zip(cfg.garments, garments)})
    # 3. Shape pairs of body vertices and transferred garment points.
    shapes = spaces.sample_shapes(rng, cfg.shapes)
    shaped = body.rest(shapes)
    g_all = np.concatenate([gv for gv, _ in garments])
    recs["shape"] = []
    for s in range(cfg.shapes):
        sv = _np(shaped.vertices[s])
        recs["shape"].append({"points_mean": np.concatenate([canon[0], g_all]).astype(np.float32),
                              "points_shaped": np.concatenate([sv, _transfer(g_all, canon[0], sv, shell)]).astype(np.float32),
                              "beta_s": shapes[s].astype(np.float32)})
    # 4. Skinning: body vertices, garment points and jittered points near the skin.
    jitter = canon[0][rng.choice(len(canon[0]), 20000)] + rng.normal(0, 0.01, (20000, 3))
    extra = np.concatenate([g_all, jitter])
    w_body = _np(body.skin_weights)
    w = np.concatenate([w_body, _point_weights(extra, canon[0], shell, w_body)])
    recs["skinning"] = [{"points": np.concatenate([canon[0], extra]).astype(np.float32),
                         "weights": w.astype(np.float32)}]
    # 5. Posed correspondences.
    recs["pose"] = _pose_records(cfg, rng, body, betas_i, shapes, canon, garments, recs["clothing"])
    data = MemoryData([f"identity{k:02d}" for k in range(cfg.identities)], list(cfg.garments), recs)
    return data, meshes
