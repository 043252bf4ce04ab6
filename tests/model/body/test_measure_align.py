"""Measurements and alignment to the mean body."""
from __future__ import annotations

import numpy as np

from core import rotations
from model.body import align, spaces
from model.body.measure import measure


def _body(body64, **shape):
    out = body64.rest(spaces.shape_vector(shape)[None])
    return out.vertices[0].numpy(), out.joints[0].numpy()


def test_mean_body_measurements_are_plausible(body64, mean_rest):
    v, j = mean_rest
    m = measure(v, body64.faces, j)
    assert abs(m["height"] - (v[:, 2].max() - v[:, 2].min())) < 0.01
    assert 1.5 < m["height"] < 1.8
    assert 0.75 < m["chest"] < 1.0 and 0.6 < m["waist"] < 0.8 and 0.8 < m["hips"] < 1.0
    assert m["waist"] < m["chest"] and m["waist"] < m["hips"]
    assert 0.28 < m["neck"] < 0.40
    assert 0.35 < m["shoulder_width"] < 0.55 and 0.4 < m["arm_length"] < 0.6
    assert 0.65 < m["inseam"] < 0.85 and m["inseam"] < m["armpit_height"] < m["height"]
    assert m["inseam"] < m["waist_height"] < m["armpit_height"]
    # the rise passes down the front, under the crotch and up the back: longer than both drops
    drop = m["waist_height"] - m["inseam"]
    assert 2 * drop + 0.1 < m["crotch_length"] < 2 * drop + 0.5


def test_height_rises_monotonically_with_the_height_phenotype(body64):
    heights = []
    for h in np.linspace(0.0, 1.0, 5):
        v, j = _body(body64, height=h)
        m = measure(v, body64.faces, j)
        assert abs(m["height"] - np.ptp(v[:, 2])) < 0.01  # the bounding-box height
        heights.append(m["height"])
    assert np.all(np.diff(heights) > 0)


def test_heavier_bodies_have_larger_girths(body64):
    light, heavy = (measure(v, body64.faces, j)
                    for v, j in (_body(body64, weight=0.1), _body(body64, weight=0.9)))
    assert heavy["chest"] > light["chest"] + 0.02
    for key in ("waist", "hips"):
        assert heavy[key] > light[key] + 0.05


def test_kabsch_recovers_a_rigid_motion(rng):
    pts = rng.normal(size=(6, 3))
    r = rotations.rotvec_to_matrix(rng.normal(size=3))
    t = rng.normal(size=3)
    r_est, t_est = align.kabsch(pts, pts @ r.T + t)
    assert np.allclose(r_est, r) and np.allclose(t_est, t)


def test_align_to_mean(body64, mean_rest, rng):
    _, mean_j = mean_rest
    # The mean body aligns to itself with the identity.
    a = align.align_to_mean(mean_j, mean_j)
    assert np.allclose(a.r, np.eye(3)) and np.allclose(a.t, 0)
    # A moved mean body comes back exactly: v' = r^-1 (v - t).
    r = rotations.rotvec_to_matrix(np.array([0.1, -0.2, 0.3]))
    t = np.array([0.3, -0.1, 0.2])
    v, j = mean_rest
    a = align.align_to_mean(j @ r.T + t, mean_j, vertices=v @ r.T + t)
    assert np.allclose(a.r, r) and np.allclose(a.t, t)
    assert np.abs(a.vertices - v).max() < 1e-9
    # Other shapes: the landmarks match the mean body's in the least-squares sense.
    out = body64.rest(rng.uniform(0, 1, (3, 6)))
    batch = align.align_to_mean(out.joints.numpy(), mean_j, out.vertices.numpy())
    assert batch.vertices.shape == (3, body64.n_vertices, 3)
    assert (align.landmark_error(batch, mean_j) < 0.2).all()
    assert np.allclose(np.linalg.det(batch.r), 1.0)
