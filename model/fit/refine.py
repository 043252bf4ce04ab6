"""The optional non-rigid refinement after a fit (the paper's "further refinement"): the fitted
body and garment meshes move vertex by vertex toward the input, beyond what the latent spaces
can express (wrinkles, a pocket, hair), while keeping their own shape locally.

    vertices, report = refine_meshes([body, garment], input_points, RefineConfig(), depth=terms)

Unknowns: an offset (V, 3) m per vertex of the meshes together. Objective (Adam, a step budget):
- chamfer both ways between the input points and the meshes' exposed vertices (the garment's,
  and the body's that the garment does not cover: closer than `covered_distance` to it), each
  direction truncated at `max_distance` so that holes in the input and stray points do not drag
  the surface; for a depth map only the vertices the camera sees count, and every vertex pays the
  free-space term (`model.fit.depth_terms`);
- an image (`image=`, `model.fit.image_terms`): its 2D chamfer per part instead, between the
  seen exposed vertices projected and the parsing's pixels (garment vertices against the garment's,
  the uncovered body's covering the skin's, all of them inside the person's silhouette), plus the
  free-space term; and each offset loses its component along its vertex's ray from the camera:
  an image says nothing about depth, so the refinement must not invent any;
- smoothness by parametrisation: d = (I + lambda L)^-1 w with L the meshes' graph Laplacian and w
  the optimised variable, so that every step moves a smooth patch rather than single vertices
  (the details that come out are the input's, not the optimiser's noise); and a small ||d||^2.
Covered body vertices are carried by the smoothness only; at the end the fit's collision fix runs
again (garment vertices inside the refined body pushed out).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from model.fit.depth_terms import DepthTerms
from model.fit.image_terms import GARMENT_LABEL, SKIN_LABEL, ImageTerms

Mesh = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, kw_only=True)
class RefineConfig:
    steps: int = 100
    """Adam steps (0: no refinement)."""
    lr: float = 1e-3
    """Adam learning rate (metres per step, roughly), falling linearly to a tenth."""
    image_lr: float = 3e-3
    """The learning rate of an image's refinement. Its silhouette terms pull only where outlines
    disagree, by pixels: on four rendered records, 300 steps took the skin IoU to 0.89-0.91 at
    1e-3 and to 0.90-0.92 at 3e-3, the 3D chamfer within 0.1 cm of the unrefined fit's."""
    points: int = 8000
    """Input points drawn per step (every exposed vertex is matched each step)."""
    max_distance: float = 0.03
    """m: pairs farther apart than this do not pull (holes, stray points, unexplained parts)."""
    smoothness: float = 20.0
    """lambda of the offsets' parametrisation d = (I + lambda L)^-1 w: larger, smoother steps."""
    offset_weight: float = 1.0
    """Weight of ||d||^2 (mean over the vertices)."""
    covered_distance: float = 0.02
    """m: body vertices this close to the garment are covered (invisible) and follow by smoothness."""
    free_space_weight: float = 1.0
    """Depth inputs: weight of the free-space term."""
    seed: int = 0


def _smoothing(faces: np.ndarray, n: int, strength: float):
    """The factorised (I + strength L) (n, n), L = D - A the mesh graph's combinatorial Laplacian
    (SPD, so one sparse LU serves every step)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    from core.mesh import unique_edges

    e = unique_edges(faces)[0]
    a = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    lap = sp.diags(np.asarray(a.sum(1)).ravel()) - a
    return splu((sp.identity(n) + strength * lap).tocsc())


class _Smooth(torch.autograd.Function):
    """x = M^-1 w and, M being symmetric, dL/dw = M^-1 dL/dx: a gradient step on w moves x
    smoothly (Nicolet et al. 2021, "Large steps in inverse rendering")."""

    @staticmethod
    def forward(ctx, w: torch.Tensor, lu) -> torch.Tensor:
        ctx.lu = lu
        return torch.as_tensor(lu.solve(w.detach().double().numpy()), dtype=w.dtype)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        return torch.as_tensor(ctx.lu.solve(grad.double().numpy()), dtype=grad.dtype), None


def exposed_vertices(body: Mesh, garment: Mesh, covered_distance: float) -> np.ndarray:
    """(Vb + Vg,) bool: the garment's vertices and the body's farther than covered_distance from
    every garment vertex."""
    from model.eval.metrics import nearest

    vb, vg = np.asarray(body[0], np.float64), np.asarray(garment[0], np.float64)
    body_free = nearest(vb, vg)[0] > covered_distance if len(garment[1]) else np.ones(len(vb), bool)
    return np.concatenate([body_free, np.ones(len(vg), bool)])


def refine_meshes(body: Mesh, garment: Mesh, points: np.ndarray, cfg: RefineConfig = RefineConfig(),
                  depth: DepthTerms | None = None, camera=None, image: ImageTerms | None = None
                  ) -> tuple[Mesh, Mesh, dict]:
    """Refined (body, garment) meshes (same faces) and a report (steps, losses, offsets in cm).

    body, garment: (V, 3) m ours, (F, 3) meshes of the fit (the garment may be empty); points
    (N, 3) m: the input in the same frame. depth + camera: a depth map's terms and its camera
    (`model.fit.Camera`; the seen vertices are the corners of the faces it renders). image: a
    parsed image's terms (points then unused, its camera `image.view`)."""
    from scipy.spatial import cKDTree

    from model.fit.camera import render_faces

    vb, vg = np.asarray(body[0], np.float64), np.asarray(garment[0], np.float64)
    fb, fg = np.asarray(body[1], np.int64), np.asarray(garment[1], np.int64)
    v0 = torch.as_tensor(np.concatenate([vb, vg]), dtype=torch.float32)
    faces = np.concatenate([fb, fg + len(vb)]) if len(fg) else fb
    n = len(v0)
    if cfg.steps == 0 or n == 0:
        return body, garment, {"steps": 0}
    exposed = exposed_vertices(body, garment, cfg.covered_distance)
    camera = image.view if image is not None else camera
    if depth is not None or image is not None:
        seen_faces = render_faces(v0.numpy(), faces, camera)
        seen = np.zeros(n, bool)
        seen[faces[np.unique(seen_faces[seen_faces >= 0])].reshape(-1)] = True
        exposed &= seen
    if not exposed.any():  # nothing of the fit faces the input (a fit off the camera): leave it
        return body, garment, {"steps": 0, "note": "no exposed vertex: nothing refined"}
    idx = torch.as_tensor(np.nonzero(exposed)[0])
    lu = _smoothing(faces, n, cfg.smoothness)
    if image is not None:
        labels = torch.as_tensor(np.r_[np.full(len(vb), SKIN_LABEL), np.full(len(vg), GARMENT_LABEL)])[idx]
        every = torch.ones(len(idx), dtype=torch.bool)
        ray = v0 - torch.as_tensor(camera.pose[:3, 3], dtype=torch.float32)
        ray = ray / ray.norm(dim=1, keepdim=True).clamp_min(1e-9)  # (V, 3) unit, from the camera
        gen = torch.Generator().manual_seed(cfg.seed)
    else:
        scan_np = np.asarray(points, np.float64)
        scan = torch.as_tensor(scan_np, dtype=torch.float32)
        scan_tree = cKDTree(scan_np)
        rng = np.random.default_rng(cfg.seed)
    w = torch.zeros_like(v0, requires_grad=True)
    opt = torch.optim.Adam([w], lr=cfg.lr if image is None else cfg.image_lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda t: 1.0 - 0.9 * t / cfg.steps)  # settle, not jitter
    losses = []
    def offsets(w: torch.Tensor) -> torch.Tensor:
        d = _Smooth.apply(w, lu)
        return d if image is None else d - (d * ray).sum(1, keepdim=True) * ray  # in the image plane

    for _ in range(cfg.steps):
        offset = offsets(w)
        x = v0 + offset
        seen_v = x[idx]
        if image is not None:
            loss = image.silhouette_loss(seen_v, labels, every, by_part=True, generator=gen)
            loss = loss + cfg.free_space_weight * image.camera.free_space(x)
        else:
            pick = rng.choice(len(scan), min(cfg.points, len(scan)), replace=False)
            # nearest pairs found on the current positions (a k-d tree, no gradient), distances
            # differentiated: exact nearest neighbours at the cost of two tree queries per step
            here = seen_v.detach().numpy()
            to_mesh = torch.as_tensor(cKDTree(here).query(scan_np[pick])[1])
            to_scan = torch.as_tensor(scan_tree.query(here)[1])
            d_in = (scan[pick] - seen_v[to_mesh]).norm(dim=1)
            d_out = (seen_v - scan[to_scan]).norm(dim=1)
            loss = (d_in * (d_in < cfg.max_distance)).mean() + (d_out * (d_out < cfg.max_distance)).mean()
            if depth is not None:
                loss = loss + cfg.free_space_weight * depth.free_space(x)
        loss = loss + cfg.offset_weight * offset.pow(2).sum(1).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        schedule.step()
        losses.append(float(loss.detach()))
    with torch.no_grad():
        out = (v0 + offsets(w)).numpy().astype(np.float64)
    new_body, new_garment = out[:len(vb)], out[len(vb):]
    pushed = 0
    if len(fg):  # the fit's own collision fix: no garment vertex inside the refined body
        from model.extract.collision import push_out

        new_garment, pushed = push_out(new_garment, new_body, fb)
    moved = np.linalg.norm(out - v0.numpy(), axis=1) * 100
    report = {"steps": cfg.steps, "loss_first": losses[0], "loss_last": losses[-1],
              "offset_cm": {"median": float(np.median(moved)), "p95": float(np.quantile(moved, 0.95)),
                            "max": float(moved.max())},
              "exposed_vertices": int(exposed.sum()), "vertices": n, "garment_pushed_out": int(pushed)}
    return (new_body.astype(np.float32), fb), (new_garment.astype(np.float32), fg), report
