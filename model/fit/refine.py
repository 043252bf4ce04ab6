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
- an image (`image=`, `model.fit.image_terms`): its 2D chamfer per part instead, between samples
  of the faces the camera sees (about one per person pixel, `_image_term`) projected and the
  parsing's pixels (garment samples against the garment's, the body's covering the skin's, all of
  them inside the person's silhouette), plus the free-space term; and each offset loses its
  component along its vertex's ray from the camera: an image says nothing about depth, so the
  refinement must not invent any;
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
    """The learning rate of an image's refinement: its silhouette terms pull only where outlines
    disagree, by pixels (with vertex samples, 300 steps took four rendered records' skin IoU to
    0.89-0.91 at 1e-3 and 0.90-0.92 at 3e-3)."""
    points: int = 8000
    """Input points drawn per step (every exposed vertex is matched each step)."""
    image_samples_per_pixel: float = 1.0
    """An image's refinement: samples on the seen faces per person pixel (`_image_term`)."""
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


def _points_term(points: np.ndarray, idx: torch.Tensor, cfg: RefineConfig, depth: DepthTerms | None):
    """The data term toward input points (module doc) of the exposed vertices idx (K,): x (V, 3) -> loss."""
    from scipy.spatial import cKDTree

    scan_np = np.asarray(points, np.float64)
    scan = torch.as_tensor(scan_np, dtype=torch.float32)
    scan_tree = cKDTree(scan_np)
    rng = np.random.default_rng(cfg.seed)

    def term(x: torch.Tensor) -> torch.Tensor:
        seen_v = x[idx]
        pick = rng.choice(len(scan), min(cfg.points, len(scan)), replace=False)
        # nearest pairs found on the current positions (a k-d tree, no gradient), distances
        # differentiated: exact nearest neighbours at the cost of two tree queries per step
        here = seen_v.detach().numpy()
        to_mesh = torch.as_tensor(cKDTree(here).query(scan_np[pick])[1])
        to_scan = torch.as_tensor(scan_tree.query(here)[1])
        d_in = (scan[pick] - seen_v[to_mesh]).norm(dim=1)
        d_out = (seen_v - scan[to_scan]).norm(dim=1)
        loss = (d_in * (d_in < cfg.max_distance)).mean() + (d_out * (d_out < cfg.max_distance)).mean()
        return loss if depth is None else loss + cfg.free_space_weight * depth.free_space(x)

    return term


def _image_term(image: ImageTerms, v0: torch.Tensor, faces: np.ndarray, labels: np.ndarray, seen: np.ndarray,
                cfg: RefineConfig):
    """The data term toward an image's silhouettes (module doc) on samples of the faces the camera
    sees (seen (S,) face ids; labels (F,) per face), drawn once by their area in the image, about
    `image_samples_per_pixel` per person pixel, and carried by the vertices (x (V, 3) -> loss).
    Vertices alone are sparser than pixels (a 128 grid's spacing is 3-5 px at 580 px tall), and a
    region's chamfer puts sparse points at the centres of their share of it: the refined outline
    stayed a pixel inside the parsing's everywhere (the skin's IoU 0.87-0.93)."""
    rng = np.random.default_rng(cfg.seed)
    u, v, _ = (c.detach().numpy() for c in image.camera.project(v0))
    f = faces[seen]
    a, b, c = (np.stack([u[f[:, k]], v[f[:, k]]], 1) for k in range(3))
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]) + 1e-12
    count = max(int(cfg.image_samples_per_pixel * len(image.pixels[2])), 1)
    pick = rng.choice(len(f), count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)  # uniform in each triangle
    weights = torch.as_tensor(np.stack([1 - r1, r1 * (1 - r2), r1 * r2], 1), dtype=torch.float32)
    corners = torch.as_tensor(f[pick])
    sample_labels = torch.as_tensor(labels[seen][pick])
    every = torch.ones(count, dtype=torch.bool)
    gen = torch.Generator().manual_seed(cfg.seed)

    def term(x: torch.Tensor) -> torch.Tensor:
        points = (x[corners] * weights[..., None]).sum(1)
        loss = image.silhouette_loss(points, sample_labels, every, by_part=True, generator=gen)
        return loss + cfg.free_space_weight * image.camera.free_space(x)

    return term


def refine_meshes(body: Mesh, garment: Mesh, points: np.ndarray, cfg: RefineConfig = RefineConfig(),
                  depth: DepthTerms | None = None, camera=None, image: ImageTerms | None = None
                  ) -> tuple[Mesh, Mesh, dict]:
    """Refined (body, garment) meshes (same faces) and a report (steps, losses, offsets in cm).

    body, garment: (V, 3) m ours, (F, 3) meshes of the fit (the garment may be empty); points
    (N, 3) m: the input in the same frame. depth + camera: a depth map's terms and its camera
    (`model.fit.Camera`; the seen vertices are the corners of the faces it renders). image: a
    parsed image's terms (points then unused, its camera `image.view`)."""
    from model.fit.camera import render_faces

    vb, vg = np.asarray(body[0], np.float64), np.asarray(garment[0], np.float64)
    fb, fg = np.asarray(body[1], np.int64), np.asarray(garment[1], np.int64)
    v0 = torch.as_tensor(np.concatenate([vb, vg]), dtype=torch.float32)
    faces = np.concatenate([fb, fg + len(vb)]) if len(fg) else fb
    n = len(v0)
    if cfg.steps == 0 or n == 0:
        return body, garment, {"steps": 0}
    camera = image.view if image is not None else camera
    if depth is not None or image is not None:
        seen_faces = np.unique(render_faces(v0.numpy(), faces, camera))
        seen_faces = seen_faces[seen_faces >= 0]
        seen = np.zeros(n, bool)
        seen[faces[seen_faces].reshape(-1)] = True
    # an image is matched on the faces it sees; points on the vertices they can reach (the
    # garment's, the uncovered body's), of a depth map only those the camera sees
    exposed = seen if image is not None else exposed_vertices(body, garment, cfg.covered_distance)
    if depth is not None:
        exposed &= seen
    if not exposed.any():  # nothing of the fit faces the input (a fit off the camera): leave it
        return body, garment, {"steps": 0, "note": "no exposed vertex: nothing refined"}
    lu = _smoothing(faces, n, cfg.smoothness)
    if image is not None:
        labels = np.r_[np.full(len(fb), SKIN_LABEL), np.full(len(fg), GARMENT_LABEL)]  # per face
        data_term = _image_term(image, v0, faces, labels, seen_faces, cfg)
        ray = v0 - torch.as_tensor(camera.pose[:3, 3], dtype=torch.float32)
        ray = ray / ray.norm(dim=1, keepdim=True).clamp_min(1e-9)  # (V, 3) unit, from the camera
    else:
        data_term = _points_term(points, torch.as_tensor(np.nonzero(exposed)[0]), cfg, depth)

    def offsets(w: torch.Tensor) -> torch.Tensor:
        d = _Smooth.apply(w, lu)
        return d if image is None else d - (d * ray).sum(1, keepdim=True) * ray  # in the image plane

    w = torch.zeros_like(v0, requires_grad=True)
    opt = torch.optim.Adam([w], lr=cfg.lr if image is None else cfg.image_lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda t: 1.0 - 0.9 * t / cfg.steps)  # settle, not jitter
    losses = []
    for _ in range(cfg.steps):
        offset = offsets(w)
        x = v0 + offset
        loss = data_term(x)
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
