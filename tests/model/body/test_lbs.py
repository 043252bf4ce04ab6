"""Skinning: LBS then inverse LBS round trips; FK; weights for points near the body."""
from __future__ import annotations

import numpy as np
import torch

from model.body import lbs, poses
from model.body.spaces import POSE_JOINTS


def test_lbs_then_inverse_lbs_round_trips(body64, rng):
    theta = np.concatenate([poses.random_pose(rng, 3),
                            np.stack([poses.named_pose(n) for n in ("sit", "arms_up")])])
    beta_s = rng.uniform(0, 1, (len(theta), 6))
    out = body64(beta_s, None, theta, transl=rng.normal(0, 0.5, (len(theta), 3)))
    back = body64.unpose(out.vertices, out.transforms)
    assert (back - out.rest_vertices).norm(dim=-1).max() < 1e-5


def test_inverse_lbs_of_float32_bodies(body, rng):
    out = body(np.full((2, 6), 0.5), None, poses.random_pose(rng, 2))
    back = body.unpose(out.vertices, out.transforms)
    assert back.dtype == torch.float32
    assert (back - out.rest_vertices).norm(dim=-1).max() < 1e-5


def test_posed_joints_follow_their_transforms(body64, rng):
    out = body64(rng.uniform(0, 1, (2, 6)), None, poses.random_pose(rng, 2))
    rest = torch.cat([out.rest_joints, torch.ones_like(out.rest_joints[..., :1])], -1)
    moved = (out.transforms @ rest[..., None])[..., :3, 0]
    assert torch.allclose(moved, out.joints, atol=1e-12)


def test_zero_pose_is_identity():
    rest = torch.randn(2, len(POSE_JOINTS), 3, dtype=torch.float64)
    from model.body.spaces import JOINT_PARENTS

    rot = torch.eye(3, dtype=torch.float64).expand(2, len(POSE_JOINTS), 3, 3)
    joints, transforms = lbs.forward_kinematics(rot, rest, JOINT_PARENTS)
    assert torch.allclose(joints, rest)
    assert torch.allclose(transforms, torch.eye(4, dtype=torch.float64).expand_as(transforms))


def test_point_weights_at_vertices_and_nearby(body, mean_rest, rng):
    vertices, _ = mean_rest
    w = body.skin_weights.double().numpy()
    idx = rng.choice(len(vertices), 300, replace=False)
    idx = idx[np.isin(idx, np.unique(body.shell_faces))]
    at = body.point_skin_weights(vertices[idx], vertices)
    assert np.abs(at - w[idx]).max() < 1e-6  # a vertex is its own closest surface point
    # Points 1 cm off the surface get convex weights close to their vertex's.
    near = vertices[idx] + rng.normal(0, 0.006, (len(idx), 3))
    wn = body.point_skin_weights(near, vertices)
    assert np.allclose(wn.sum(1), 1.0) and (wn >= -1e-12).all()
    assert np.median(np.abs(wn - w[idx]).sum(1)) < 0.3


def test_point_weights_pose_garment_points_like_the_body(body64, mean_rest, rng):
    # A point on the skin, skinned with interpolated weights, lands on the posed skin.
    vertices, _ = mean_rest
    faces = body64.shell_faces[rng.choice(len(body64.shell_faces), 200, replace=False)]
    bary = rng.dirichlet(np.ones(3), len(faces))
    points = np.einsum("nc,ncd->nd", bary, vertices[faces])
    w = body64.point_skin_weights(points, vertices)
    out = body64(np.full((1, 6), 0.5), None, poses.named_pose("walk")[None])
    posed_pts = lbs.lbs(torch.as_tensor(points)[None], torch.as_tensor(w), out.transforms)[0]
    posed_tri = out.vertices[0].numpy()[faces]
    expected = np.einsum("nc,ncd->nd", bary, posed_tri)
    assert np.abs(posed_pts.numpy() - expected).max() < 2e-3
