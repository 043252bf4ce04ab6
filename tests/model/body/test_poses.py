"""Named and random poses, joint limits."""
from __future__ import annotations

import numpy as np
import pytest

from model.body import limits, poses
from model.body.spaces import POSE_JOINTS, joint_index


def test_named_poses_are_finite_and_canonical_is_rest():
    for name in poses.POSE_NAMES:
        theta = poses.named_pose(name)
        assert theta.shape == (len(POSE_JOINTS), 3) and np.isfinite(theta).all()
    assert not poses.named_pose("canonical").any() and not poses.named_pose("a_pose").any()


def test_t_pose_puts_the_arms_horizontal(body64):
    out = body64(np.full((1, 6), 0.5), None, poses.named_pose("t_pose")[None])
    j = out.joints[0].numpy()
    for side, sign in (("left", 1), ("right", -1)):
        s, e, w = (j[joint_index(f"{side}_{n}")] for n in ("shoulder", "elbow", "wrist"))
        for a, b in ((s, e), (e, w)):
            d = (b - a) / np.linalg.norm(b - a)
            assert d[0] * sign > 0.99  # along +X for the left arm, -X for the right


def test_random_poses_are_seeded_and_within_limits():
    a = poses.random_pose(np.random.default_rng(7), 16)
    b = poses.random_pose(np.random.default_rng(7), 16)
    c = poses.random_pose(np.random.default_rng(8), 16)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.shape == (16, len(POSE_JOINTS), 3)
    assert limits.within_limits(a).all()
    assert limits.within_limits(poses.random_pose(np.random.default_rng(7), 4, scale=0.3)).all()


def test_limits_are_left_right_mirrors():
    for name in POSE_JOINTS:
        if name.startswith("left_"):
            left, right = joint_index(name), joint_index(name.replace("left_", "right_"))
            theta = poses.random_pose(np.random.default_rng(0), 8)
            mirrored = theta.copy()
            mirrored[:, right] = theta[:, left] * np.array([1, -1, -1])
            assert limits.within_limits(mirrored)[:, right].all()


def test_random_pose_rejects_bad_arguments():
    with pytest.raises(ValueError, match="numpy.random.Generator"):
        poses.random_pose(42, 3)
    with pytest.raises(ValueError, match="scale"):
        poses.random_pose(np.random.default_rng(0), 3, scale=2.0)
