"""The depth side of fitting and the refinement, on surfaces whose answers are known: a sphere
rendered by the pinhole camera (its depth is analytic), the free-space term and the visibility
on that sphere, the image metrics on known masks, and the refinement pulling a sphere onto a
larger, bumpy one."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.mesh import sample_surface, surface_points
from model.eval.metrics import surface_metrics
from model.fit.camera import depth_metrics, project, render_depth, render_faces
from model.fit.depth_terms import DepthTerms
from model.fit.inputs import Camera, FitInput
from model.fit.refine import RefineConfig, refine_meshes
from tests.model.eval.test_metrics import uv_sphere

SIZE, K = (160, 120), (150.0, 150.0, 79.5, 59.5)
R = 0.3  # m, the sphere's radius
DIST = 2.0  # m, camera to the sphere's centre


@pytest.fixture(scope="module")
def scene():
    """A sphere at our origin seen by a camera DIST in front (at -Y, looking along +Y, image up = +Z)."""
    v, f = uv_sphere(R, 64, 128)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # columns: camera x, y, z in ours
    pose[:3, 3] = [0.0, -DIST, 0.0]
    return v, f, Camera(pose=pose, intrinsics=K, size=SIZE)


def analytic_depth(cam: Camera) -> np.ndarray:
    """(H, W) the ray-sphere hit depth (z along the view), 0 for a miss."""
    fx, fy, cx, cy = cam.intrinsics
    v, u = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    ray = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones(u.shape)], -1)  # z = 1
    c = np.array([0.0, 0.0, DIST])  # the centre in camera coordinates
    a, b, cc = (ray ** 2).sum(-1), -2 * ray @ c, c @ c - R ** 2
    disc = b ** 2 - 4 * a * cc
    return np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)


def as_fit_input(v, f, cam) -> FitInput:
    depth = render_depth(v, f, cam)
    mask = depth > 0
    rows, cols = np.nonzero(mask)
    fx, fy, cx, cy = cam.intrinsics
    z = depth[rows, cols]
    pc = np.stack([(cols - cx) * z / fx, (rows - cy) * z / fy, z], 1)
    pts = pc @ cam.pose[:3, :3].T + cam.pose[:3, 3]
    return FitInput(points=pts, normals=None, faces=None, vertices=None, to_ours=cam.pose, source="depth",
                    camera=cam, mask=mask, depth=depth, pixels=np.stack([rows, cols], 1))


def test_a_rendered_sphere_has_its_analytic_depth(scene):
    v, f, cam = scene
    depth, truth = render_depth(v, f, cam), analytic_depth(cam)
    inner = (truth > 0) & (depth > 0)
    # facets are flat: their planes sit within R (1 - cos(pi / 64)) = 0.4 mm of the sphere, more
    # in depth only where the view grazes it (the rim)
    err = np.abs(depth[inner] - truth[inner])
    assert np.median(err) < 0.0003 and np.quantile(err, 0.95) < 0.001 and err.max() < 0.005
    assert ((depth > 0) ^ (truth > 0)).sum() < 0.03 * (truth > 0).sum()  # the rim's pixels only
    u, vv, z = project(np.array([[0.0, -R, 0.0]]), cam)  # the sphere's nearest point: the image centre
    assert (u[0], vv[0], z[0]) == pytest.approx((K[2], K[3], DIST - R))
    faces = render_faces(v, f, cam)
    assert (faces >= 0).sum() == (depth > 0).sum()
    centres = v[f[faces[faces >= 0]]].mean(1)
    assert (centres[:, 1] < 0).all()  # only the front half is seen


def test_image_metrics_of_known_masks():
    obs = np.zeros((10, 10))
    obs[:, :6] = 2.0
    fit = np.zeros((10, 10))
    fit[:, 2:8] = 2.01
    m = depth_metrics(fit, obs, obs > 0)
    assert m["silhouette_iou"] == pytest.approx(40 / 80)  # 4 shared columns of 8
    assert m["depth_error_cm"] == pytest.approx(1.0) and m["mask_covered"] == pytest.approx(4 / 6)


def test_free_space_is_zero_on_the_seen_surface_and_pulls_strays_in(scene):
    v, f, cam = scene
    terms = DepthTerms.from_input(as_fit_input(v, f, cam))
    front = torch.as_tensor(v[v[:, 1] < -0.05 * R], dtype=torch.float32)
    assert float(terms.free_space(front)) < 5e-4
    back = torch.as_tensor(v[v[:, 1] > 0.05 * R], dtype=torch.float32)  # hidden, so free of charge
    assert float(terms.free_space(back)) < 5e-4
    # a point beside the silhouette pays its distance to it, and its gradient points inward
    stray = torch.tensor([[R + 0.1, 0.0, 0.0]], requires_grad=True)
    loss = terms.free_space(stray)
    loss.backward()
    assert float(loss) == pytest.approx(0.1, abs=0.02) and float(stray.grad[0, 0]) > 0
    # a point in front of the observed surface pays the margin beyond the tolerance
    ahead = torch.tensor([[0.0, -R - 0.1, 0.0]])
    assert float(terms.free_space(ahead)) == pytest.approx(0.1 - terms.tolerance, abs=0.005)


def test_only_the_front_of_the_sphere_is_visible(scene):
    v, f, cam = scene
    terms = DepthTerms.from_input(as_fit_input(v, f, cam))
    pts = surface_points(v, f, *sample_surface(v, f, 4000, np.random.default_rng(0)))
    normals = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    seen = terms.visible(torch.as_tensor(pts, dtype=torch.float32), torch.as_tensor(normals, dtype=torch.float32),
                         spacing=float(np.sqrt(4 * np.pi * R ** 2 / 4000))).numpy()
    towards = pts[:, 1] < -0.5 * R  # within 60 degrees of the view (grazing samples may drop out)
    assert seen[towards].mean() > 0.95 and not seen[pts[:, 1] > 0.05 * R].any()
    # a second sphere hidden right behind the first is occluded, though it faces the camera
    hidden = pts[towards] + [0.0, 3 * R, 0.0]
    seen2 = terms.visible(torch.as_tensor(np.concatenate([pts[towards], hidden]), dtype=torch.float32),
                          torch.as_tensor(np.concatenate([normals[towards]] * 2), dtype=torch.float32), spacing=0.015)
    assert seen2[len(hidden):].float().mean() < 0.05


def bumpy(v: np.ndarray) -> np.ndarray:
    """The sphere 1 cm larger, with a smooth 2 cm bump on its front."""
    r = np.linalg.norm(v, axis=1, keepdims=True)
    u = v / r
    bump = 0.02 * np.exp(-((u[:, 1] + 1) / 0.15) ** 2)[:, None]  # around -Y, the front
    return u * (R + 0.01 + bump)


def test_refinement_pulls_the_surface_onto_the_input(scene):
    v, f, cam = scene
    target = bumpy(v)
    pts = surface_points(target, f, *sample_surface(target, f, 20_000, np.random.default_rng(1)))
    pts += np.random.default_rng(2).normal(scale=0.001, size=pts.shape)
    empty = (np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    before = surface_metrics(v, f, pts, None)
    (rv, rf), _, report = refine_meshes((v, f), empty, pts, RefineConfig(steps=150, lr=1e-3))
    after = surface_metrics(rv, rf, pts, None)
    assert before["chamfer_cm"] > 0.9 and after["chamfer_cm"] < 0.35, (before, after)
    assert np.array_equal(rf, f) and report["steps"] == 150
    # the bump is followed, not only the radius: the front vertex moved about 3 cm
    front = np.argmin(v[:, 1])
    assert np.linalg.norm(rv[front] - v[front]) == pytest.approx(0.03, abs=0.006)
    # and the surface stays smooth: neighbours' offsets agree
    d = rv - v
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    assert np.median(np.linalg.norm(d[e[:, 0]] - d[e[:, 1]], axis=1)) < 0.002


def test_refinement_of_a_depth_input_moves_only_what_the_camera_saw(scene):
    v, f, cam = scene
    target = bumpy(v)
    data = as_fit_input(target, f, cam)
    terms = DepthTerms.from_input(data)
    empty = (np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    (rv, _), _, report = refine_meshes((v, f), empty, data.points, RefineConfig(steps=150), depth=terms, camera=cam)
    moved = np.linalg.norm(rv - v, axis=1)
    assert np.median(moved[v[:, 1] < -0.5 * R]) > 0.008  # the front came out to the input
    assert np.median(moved[v[:, 1] > 0.5 * R]) < 0.003  # the unseen back stayed (smoothness, prior)
    assert report["exposed_vertices"] < 0.6 * len(v)
