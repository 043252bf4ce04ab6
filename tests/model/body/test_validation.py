"""Bad parameters raise ValueError naming the parameter and the fix."""
from __future__ import annotations

import numpy as np
import pytest

from model.body import poses, spaces
from model.body.spaces import IDENTITY_LABELS, POSE_JOINTS

K, J = len(IDENTITY_LABELS), len(POSE_JOINTS)


@pytest.mark.parametrize("beta_s, match", [
    (np.full((1, 6), 1.5), r"beta_s must lie in \[0.0, 1.0\]"),
    (np.full((1, 6), -0.1), r"beta_s must lie in"),
    (np.array([[0.5, np.nan, 0.5, 0.5, 0.5, 0.5]]), "beta_s contains NaN"),
    (np.full((1, 5), 0.5), r"beta_s must have shape \(B, 6\)"),
    (np.full(6, 0.5), r"beta_s must have shape \(B, 6\)"),
    ("tall", "beta_s must be numeric"),
])
def test_bad_shape_parameters(body, beta_s, match):
    with pytest.raises(ValueError, match=match):
        body(beta_s)


def test_bad_identity_and_pose_parameters(body):
    beta_s = np.full((1, 6), 0.5)
    with pytest.raises(ValueError, match=rf"beta_i must have shape \(B, {K}\)"):
        body(beta_s, np.zeros((1, K + 1)))
    with pytest.raises(ValueError, match=r"beta_i must lie in \[-1.0, 1.0\]"):
        body(beta_s, np.full((1, K), 2.0))
    with pytest.raises(ValueError, match=rf"theta must have shape \(B, {J}, 3\)"):
        body(beta_s, None, np.zeros((1, J - 1, 3)))
    with pytest.raises(ValueError, match="theta contains NaN"):
        body(beta_s, None, np.full((1, J, 3), np.nan))
    with pytest.raises(ValueError, match="transl must have shape"):
        body(beta_s, transl=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="batch sizes disagree"):
        body(np.full((2, 6), 0.5), None, np.zeros((3, J, 3)))


def test_messages_say_how_to_fix(body):
    with pytest.raises(ValueError, match="SHAPE_LABELS|phenotypes") as info:
        body(np.full((1, 6), 7.0))
    assert "0.5 = mean" in str(info.value)


def test_unknown_labels_and_names():
    with pytest.raises(ValueError, match="unknown shape label"):
        spaces.shape_vector({"hieght": 0.7})
    with pytest.raises(ValueError, match="unknown identity label"):
        spaces.identity_vector({"nose-size": 0.3})
    with pytest.raises(ValueError, match="beta_s must lie in"):
        spaces.shape_vector({"height": 1.2})
    with pytest.raises(ValueError, match="unknown pose name 'tpose'"):
        poses.named_pose("tpose")
    with pytest.raises(ValueError, match="unknown pose joint 'left_toe'"):
        poses.pose_from_dict({"left_toe": (0, 0, 10)})
    with pytest.raises(ValueError, match="3 finite numbers"):
        poses.pose_from_dict({"left_knee": (10, 0)})
    with pytest.raises(ValueError, match="unknown shape label"):
        spaces.sample_shapes(np.random.default_rng(0), 2, ranges={"iq": (0, 1)})


def test_samplers_need_a_generator_and_are_seeded():
    with pytest.raises(ValueError, match="numpy.random.Generator"):
        spaces.sample_shapes(None, 2)
    a = spaces.sample_identities(np.random.default_rng(3), 4)
    assert np.array_equal(a, spaces.sample_identities(np.random.default_rng(3), 4))
    s = spaces.sample_shapes(np.random.default_rng(3), 100, ranges={"age": (0.6, 1.0)})
    assert s.shape == (100, 6) and s[:, 1].min() >= 0.6
    spaces.validate_beta_s(s)
    spaces.validate_beta_i(a)
