"""Reverse LBS round trip on LBS-posed (unsimulated) garments and bodies; alignment to the mean
body; the one-call sample canonicalisation and its quality gate."""
from __future__ import annotations

import numpy as np
import pytest

from model.body import poses
from pipeline.canon import (Body, Garment, alignment_to_mean, canon_metrics, canonicalise, canonicalise_sample,
                            pose_points, transfer_weights, unpose_body)

from .helpers import HEAVY, body, body_model, garment


@pytest.fixture(scope="module")
def posed_tshirt():
    """A t-shirt on the heavy body, its weights, and three LBS-posed copies (random poses)."""
    b, g = body(tuple(HEAVY)), garment((("type", "tshirt"),), tuple(HEAVY))
    w = transfer_weights(g.vertices, g.faces, b.vertices, b.faces, b.weights).weights
    theta = poses.random_pose(np.random.default_rng(3), 3, scale=0.6)
    out = body_model().forward(np.repeat(b.beta, 3, 0), None, theta)
    transforms = out.transforms.numpy()
    posed = np.stack([pose_points(g.vertices, w, t) for t in transforms])
    return b, g, w, transforms, posed, out.vertices.numpy()


def test_round_trip_below_1e_5(posed_tshirt):
    b, g, w, transforms, posed, _ = posed_tshirt
    for p, t in zip(posed, transforms):
        c = canonicalise(p, g.faces, w, t, reference=g.vertices)
        assert np.abs(c.vertices - g.vertices).max() < 1e-5
        assert c.metrics.round_trip_max < 1e-5 and c.metrics.round_trip_mean <= c.metrics.round_trip_max
        assert c.metrics.flipped_vs_reference == 0
        assert c.metrics.edge_ratio_ref_min > 1 - 1e-6 and c.metrics.edge_ratio_ref_max < 1 + 1e-6


def test_body_unposes_to_rest(posed_tshirt):
    b, _, _, transforms, _, posed_bodies = posed_tshirt
    for pv, t in zip(posed_bodies, transforms):
        assert np.abs(unpose_body(pv, b.weights, t) - b.vertices).max() < 1e-5


def test_metrics_see_a_flip_and_a_stretch(posed_tshirt):
    b, g, w, transforms, posed, _ = posed_tshirt
    bad = g.vertices.copy()
    f0 = g.faces[0]
    bad[f0[0]], bad[f0[1]] = g.vertices[f0[1]], g.vertices[f0[0]]  # swap two corners: triangle 0 flips
    m = canon_metrics(bad, pose_points(g.vertices, w, transforms[0]), g.faces, w, transforms[0], reference=g.vertices)
    assert m.flipped_vs_reference >= 1
    assert m.edge_ratio_ref_max > 1.0 or m.edge_ratio_ref_min < 1.0


def test_alignment_matches_the_mean_landmarks():
    heavy, mean = body(tuple(HEAVY)), body()
    al = alignment_to_mean(heavy.joints, mean.joints)
    assert np.allclose(al.r @ al.r.T, np.eye(3), atol=1e-12) and np.linalg.det(al.r) > 0
    from model.body.align import LANDMARKS

    aligned = al.points(heavy.joints)[LANDMARKS]
    # rigid only: the residual is the shape difference, and smaller than before aligning
    assert np.sqrt(((aligned - mean.joints[LANDMARKS]) ** 2).sum(1).mean()) == pytest.approx(al.landmark_rms)
    before = np.sqrt(((heavy.joints[LANDMARKS] - mean.joints[LANDMARKS]) ** 2).sum(1).mean())
    assert al.landmark_rms <= before


def test_aligned_transforms_pose_aligned_points(posed_tshirt):
    b, g, w, transforms, posed, _ = posed_tshirt
    al = alignment_to_mean(b.joints, body().joints)
    t_al = al.transforms(transforms[0])
    np.testing.assert_allclose(pose_points(al.points(g.vertices), w, t_al), al.points(posed[0]), atol=1e-10)


def test_canonicalise_sample_end_to_end(posed_tshirt):
    b, g, _, transforms, posed, _ = posed_tshirt
    mean = body()
    out = canonicalise_sample(Body(vertices=b.vertices, faces=b.faces, weights=b.weights, joints=b.joints),
                              Garment(vertices=g.vertices, faces=g.faces), posed, transforms,
                              Body(vertices=mean.vertices, faces=mean.faces, weights=mean.weights, joints=mean.joints))
    assert out.canonical.shape == posed.shape and not out.failures
    assert max(m.round_trip_max for m in out.metrics) < 1e-5
    assert out.mean_shape.vertices.shape == g.vertices.shape
    summary = out.summary()
    assert summary["worst_pose"]["round_trip_max"] < 1e-5 and summary["failures"] == []
    # The quality gate names the pose and the figure that failed.
    from pipeline.canon import CanonConfig

    strict = canonicalise_sample(Body(vertices=b.vertices, faces=b.faces, weights=b.weights, joints=b.joints),
                                 Garment(vertices=g.vertices, faces=g.faces), posed[:1], transforms[:1],
                                 Body(vertices=mean.vertices, faces=mean.faces, weights=mean.weights,
                                      joints=mean.joints), CanonConfig(max_round_trip=-1.0))
    assert len(strict.failures) == 1 and strict.failures[0].startswith("pose 0: round trip")


def test_aligned_theta_poses_the_aligned_body():
    """What the pose records rely on: posing the aligned rest body with its aligned rest joints
    and theta @ r (each axis-angle rotated into the aligned frame, as the canon stage stores it)
    gives the aligned posed body exactly (model.nets.kinematics, the model's own LBS)."""
    import torch

    from model.body.poses import named_pose
    from model.nets.kinematics import joint_transforms, skin
    from tests.pipeline.canon.helpers import body_model

    heavy, mean = body(tuple(HEAVY)), body()
    al = alignment_to_mean(heavy.joints, mean.joints)
    assert np.degrees(np.arccos((np.trace(al.r) - 1) / 2)) > 0.01  # a real rotation, not the identity
    theta = named_pose("walk")
    with torch.no_grad():
        posed = body_model().forward(heavy.beta, None, theta[None]).vertices[0].numpy()
    t = torch.as_tensor
    transforms = joint_transforms(t(theta @ al.r)[None], t(al.points(heavy.joints))[None])
    ours = skin(t(al.points(heavy.vertices))[None], t(heavy.weights)[None], transforms)[0].numpy()
    np.testing.assert_allclose(ours, al.points(posed), atol=1e-9)
