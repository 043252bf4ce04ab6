"""Robust garment weights: sleeves follow their own arm, a skirt's hem between the legs is shared
by both legs (where nearest-vertex copying binds it to one), rows are partitions of unity."""
from __future__ import annotations

import numpy as np
import pytest

from model.body.spaces import POSE_JOINTS
from pipeline.canon import WeightTransferConfig, closest_point_weights, nearest_vertex_weights, transfer_weights
from pipeline.canon.weights import part_mask

from .helpers import body, garment, joint_ids

TORSO = joint_ids("pelvis", "spine1", "spine2", "spine3", "neck", "head", "left_clavicle", "right_clavicle")
ARM = {"l": joint_ids("left_shoulder", "left_elbow", "left_wrist"),
       "r": joint_ids("right_shoulder", "right_elbow", "right_wrist")}
LEG = {"l": joint_ids("left_hip", "left_knee", "left_ankle"), "r": joint_ids("right_hip", "right_knee", "right_ankle")}


def _loosen_sleeves(g, b, scale):
    """The sleeves widened radially about the arm axis (shoulder -> wrist): a loose sleeve
    whose underside comes near, or over, the torso."""
    v = g.vertices.copy()
    for k, name in enumerate(g.panel_names):
        if not name.startswith("sleeve"):
            continue
        shoulder, wrist = b.joints[ARM[name[-1]][0]], b.joints[ARM[name[-1]][2]]
        axis = (wrist - shoulder) / np.linalg.norm(wrist - shoulder)
        sel = g.panel_id == k
        rel = v[sel] - shoulder
        along = rel @ axis
        v[sel] = shoulder + along[:, None] * axis + (rel - along[:, None] * axis) * scale
    return v


def _sleeve_failures(g, weights):
    """Sleeve vertices weighted mostly to the torso, or > 5% to the other arm. Armhole seam
    vertices (shared with the bodice) are not counted: half torso is right there."""
    bad = 0
    for k, name in enumerate(g.panel_names):
        if name.startswith("sleeve"):
            w = weights[(g.panel_id == k) & ~g.seam]
            other = ARM["r" if name.endswith("_l") else "l"]
            bad += int(((w[:, TORSO].sum(1) > 0.5) | (w[:, other].sum(1) > 0.05)).sum())
    return bad


@pytest.fixture(scope="module")
def mean_body():
    return body()


@pytest.fixture(scope="module")
def longsleeve():
    return garment((("type", "longsleeve"),))


def test_rows_are_partitions_of_unity(mean_body, longsleeve):
    out = transfer_weights(longsleeve.vertices, longsleeve.faces, mean_body.vertices, mean_body.faces,
                           mean_body.weights)
    assert out.weights.shape == (len(longsleeve.vertices), mean_body.weights.shape[1])
    assert out.weights.min() >= 0
    np.testing.assert_allclose(out.weights.sum(1), 1, atol=1e-9)
    assert 0.05 < out.matched.mean() < 1 and not out.fallback.any()


def test_sleeves_follow_their_own_arm(mean_body, longsleeve):
    out = transfer_weights(longsleeve.vertices, longsleeve.faces, mean_body.vertices, mean_body.faces,
                           mean_body.weights)
    assert _sleeve_failures(longsleeve, out.weights) == 0


def test_loose_sleeves_robust_beats_nearest(mean_body, longsleeve):
    """Widened 1.6x, the sleeve's underside is nearer the torso than the arm: nearest copying
    binds it to the torso; the robust transfer with the pattern's part mask never does."""
    v = _loosen_sleeves(longsleeve, mean_body, 1.6)
    nearest = nearest_vertex_weights(v, mean_body.vertices, mean_body.weights)
    closest = closest_point_weights(v, mean_body.vertices, mean_body.faces, mean_body.weights)
    mask = part_mask(longsleeve.panel_frames, longsleeve.panel_id, POSE_JOINTS)
    robust = transfer_weights(v, longsleeve.faces, mean_body.vertices, mean_body.faces, mean_body.weights,
                              allowed=mask)
    plain = transfer_weights(v, longsleeve.faces, mean_body.vertices, mean_body.faces, mean_body.weights)
    assert _sleeve_failures(longsleeve, nearest) > 0 and _sleeve_failures(longsleeve, closest) > 0
    assert _sleeve_failures(longsleeve, robust.weights) == 0
    assert _sleeve_failures(longsleeve, plain.weights) <= _sleeve_failures(longsleeve, nearest)


@pytest.mark.parametrize("style", ["pencil", "aline"])
def test_skirt_hem_between_the_legs_is_shared(mean_body, style):
    g = garment((("type", "skirt"), ("style", style)))
    mid = g.hem & (np.abs(g.vertices[:, 0]) < 0.015)
    assert mid.sum() >= 2
    robust = transfer_weights(g.vertices, g.faces, mean_body.vertices, mean_body.faces, mean_body.weights).weights
    nearest = nearest_vertex_weights(g.vertices, mean_body.vertices, mean_body.weights)

    def imbalance(w):
        return np.abs(w[mid][:, LEG["l"]].sum(1) - w[mid][:, LEG["r"]].sum(1))

    assert imbalance(robust).max() < 0.35, imbalance(robust)
    assert imbalance(nearest).max() > 0.9  # nearest: all on one leg
    assert imbalance(robust).mean() < imbalance(nearest).mean()


def test_component_without_match_falls_back(mean_body):
    # A triangle floating 1 m in front of the body has no match: it copies its closest point.
    g = garment((("type", "skirt"), ("style", "pencil")))
    far = np.array([[0.0, -1.0, 0.0], [0.05, -1.0, 0.0], [0.0, -1.0, 0.05]])
    v = np.concatenate([g.vertices, far])
    f = np.concatenate([g.faces, [[len(g.vertices), len(g.vertices) + 1, len(g.vertices) + 2]]])
    out = transfer_weights(v, f, mean_body.vertices, mean_body.faces, mean_body.weights,
                           WeightTransferConfig(order=2))
    assert out.fallback[-3:].all() and not out.fallback[:-3].any()
    ref = closest_point_weights(far, mean_body.vertices, mean_body.faces, mean_body.weights)
    np.testing.assert_allclose(out.weights[-3:], ref, atol=1e-9)
    np.testing.assert_allclose(out.weights.sum(1), 1, atol=1e-9)


def test_unwelded_panels_with_seams_agree_across_them(mean_body):
    from .helpers import box_mesh

    box, _ = box_mesh((("type", "tshirt"),))
    pairs = box.stitch_pairs
    with_seams = transfer_weights(box.vertices, box.faces, mean_body.vertices, mean_body.faces, mean_body.weights,
                                  seams=pairs).weights
    without = transfer_weights(box.vertices, box.faces, mean_body.vertices, mean_body.faces,
                               mean_body.weights).weights

    def jump(w):
        return np.abs(w[pairs[:, 0]] - w[pairs[:, 1]]).sum(1)

    assert jump(with_seams).max() < 1e-12 and jump(without).mean() > 0.01


def test_lifted_leg_weights_go_to_the_pelvis(mean_body):
    """A skirt's thigh share moves onto the pelvis on the lifted vertices only; rows stay
    partitions of unity."""
    from pipeline.canon.weights import lift_leg_weights

    g = garment((("type", "skirt"), ("style", "aline")))
    w = transfer_weights(g.vertices, g.faces, mean_body.vertices, mean_body.faces, mean_body.weights).weights
    legs = LEG["l"] + LEG["r"]
    assert w[g.hem][:, legs].sum(1).mean() > 0.2  # the hem follows the thighs in part, as transferred
    lift = g.hem.copy()
    out = lift_leg_weights(w, lift, POSE_JOINTS)
    np.testing.assert_allclose(out.sum(1), 1.0, atol=1e-12)
    assert np.abs(out[lift][:, legs]).max() == 0.0
    pelvis = POSE_JOINTS.index("pelvis")
    np.testing.assert_allclose(out[lift, pelvis], w[lift, pelvis] + w[lift][:, legs].sum(1))
    np.testing.assert_array_equal(out[~lift], w[~lift])
