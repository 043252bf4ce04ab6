"""Quality metrics on hand-made geometry with known answers, and the pass/fail check."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import igl  # noqa: F401

from pipeline.sim import ClothMesh, QualityThresholds, check_quality  # noqa: E402
from pipeline.sim.quality import crossing_edges, penetration, self_intersections, stretch  # noqa: E402

CUBE_V = np.array(list(itertools.product([0, 1], [0, 1], [0, 1])), float)
CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                   [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def test_penetration_counts_and_depth():
    pts = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.9], [2, 2, 2]])
    count, depth, overlap = penetration(CUBE_V, CUBE_F, pts)
    assert count == 2 and depth == pytest.approx(0.5, abs=1e-9) and overlap == 0
    assert penetration(CUBE_V, CUBE_F, pts[2:]) == (0, 0.0, 0)


def test_penetration_inside_two_overlapping_parts_is_counted_apart():
    # one mesh of two unit cubes overlapping in x in [0.5, 1] (a self-intersecting body): a point
    # in the shared region is inside both parts (winding 2), one in a single part is penetrating
    v = np.concatenate([CUBE_V, CUBE_V + [0.5, 0, 0]])
    f = np.concatenate([CUBE_F, CUBE_F + 8])
    pts = np.array([[0.75, 0.5, 0.5], [0.2, 0.5, 0.5], [1.4, 0.5, 0.5], [3, 3, 3]])
    count, depth, overlap = penetration(v, f, pts)
    assert (count, overlap) == (2, 1)
    assert depth == pytest.approx(0.2, abs=1e-9)  # the overlap point's depth is not the deepest


def test_crossing_edges_need_both_ends_outside_and_length_inside():
    x = np.array([[-1, 0.5, 0.5], [2, 0.5, 0.5], [-1, 0.5, 2], [2, 0.5, 2], [0.5, 0.5, 0.5]])
    edges = np.array([[0, 1], [2, 3], [0, 4]])
    assert crossing_edges(CUBE_V, CUBE_F, x, edges) == 1  # [0, 4] ends inside: a penetration, not a crossing
    assert crossing_edges(CUBE_V, CUBE_F, x, edges, min_inside=1.5) == 0


def test_self_intersections_of_two_crossing_triangles():
    x = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [1.5, 1.5, 0.0]])
    assert self_intersections(x, np.array([[0, 1, 2], [3, 4, 5]])) == 1
    assert self_intersections(x + np.repeat([[0, 0, 0], [0, 0, 2]], 3, axis=0), np.array([[0, 1, 2], [3, 4, 5]])) == 0
    assert self_intersections(x, np.array([[0, 1, 2], [0, 4, 5]])) == 0  # sharing a vertex is adjacency


def test_stretch_against_the_rest_shape():
    uv = np.array([[[0, 0], [1, 0], [0, 1]]], float)
    cloth = ClothMesh(np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]]), uv,
                      np.zeros(1, int), -np.ones(3, int))
    s_max, s_mean = stretch(cloth)
    assert s_max == pytest.approx(2.0) and s_mean == pytest.approx((2 + np.sqrt(5) / np.sqrt(2) + 1) / 3)


def test_check_quality_reasons():
    good = {"penetrating": 0, "max_depth": 0.0, "crossing_edges": 0, "self_intersections": 3,
            "self_intersection_ratio": 0.003, "max_stretch": 1.2,
            "mean_stretch": 1.02, "seam_gap": 0.005, "settled": True, "frames": 120}
    assert check_quality(good) == (True, "ok")
    ok, reason = check_quality({**good, "penetrating": 4})
    assert not ok and "inside the body" in reason
    ok, reason = check_quality({**good, "settled": False})
    assert not ok and "not settled" in reason
    assert check_quality({**good, "settled": False}, QualityThresholds(require_settled=False))[0]
    ok, reason = check_quality({**good, "failure": "nan: non-finite cloth positions (sew frame 3)"})
    assert not ok and reason.startswith("nan")


def test_drop_gate_catches_a_garment_that_slid_down():
    from pipeline.sim import check_quality
    from pipeline.sim.draping import top_drop

    rng = np.random.default_rng(0)
    placed = rng.uniform(-0.2, 0.2, (500, 3))
    resting = placed + [0.0, 0.0, -0.01]          # settled onto the body by a centimetre
    fallen = placed + [0.0, 0.0, -0.45]           # a skirt that slid over the hips
    assert abs(top_drop(placed, resting) - 0.01) < 1e-9
    assert check_quality({"drop": top_drop(placed, resting)})[0]
    ok, reason = check_quality({"drop": top_drop(placed, fallen)})
    assert not ok and "(drop)" in reason
