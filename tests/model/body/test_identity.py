"""Identity = head/face only: the body below the neck never moves (0.5 mm), in any shape or pose.

"Below the neck" is the vertex set outside ``body.head_vertices``: the vertices lower than the
base of the neck (the neck joint) on the mean body. Geometrically that is "below the neck joint's
height" for ordinary bodies; for some extreme ones (babies, short heavy bodies with a double chin)
the chin hangs below the neck joint's height, and those chin vertices remain head vertices.
"""
from __future__ import annotations

import numpy as np
import torch

from model.body import poses, spaces
from model.body.spaces import IDENTITY_LABELS, POSE_JOINTS

LIMIT_M = 5e-4


def test_selected_targets_never_leak_below_the_neck(body):
    # The hard head mask removes nothing: the chosen targets are exactly zero outside it,
    # so the masked mesh stays continuous.
    assert body.identity_leak < 1e-6


def test_identity_keeps_the_body_below_the_neck_at_rest(body64, rng):
    beta_s = np.vstack([np.full(6, 0.5), rng.uniform(0.25, 0.75, (5, 6))])
    beta_i = rng.uniform(-1, 1, (6, len(IDENTITY_LABELS)))
    neutral = body64.rest(beta_s)
    changed = body64.rest(beta_s, beta_i)
    neck_z = neutral.joints[:, POSE_JOINTS.index("neck"), 2]
    below = neutral.vertices[..., 2] < neck_z[:, None]  # geometric, per body
    moved = (changed.vertices - neutral.vertices).norm(dim=-1)
    assert below.sum() > 8000
    assert moved[below].max() < LIMIT_M
    assert torch.equal(changed.joints, neutral.joints)  # identity never moves a joint
    assert moved.max() > 5e-3  # but it does change the face


def test_identity_keeps_the_body_below_the_neck_in_any_shape_and_pose(body64, rng):
    theta = np.concatenate([poses.random_pose(rng, 5), poses.named_pose("walk")[None]])
    beta_s = rng.uniform(0, 1, (6, 6))
    beta_s[0, spaces.SHAPE_LABELS.index("age")] = 0.0  # a baby: the chin is below the neck joint
    beta_i = rng.uniform(-1, 1, (6, len(IDENTITY_LABELS)))
    neutral = body64(beta_s, None, theta)
    changed = body64(beta_s, beta_i, theta)
    body = np.ones(body64.n_vertices, bool)
    body[body64.head_vertices] = False
    moved = (changed.vertices - neutral.vertices).norm(dim=-1)
    assert body.sum() == 13718 - 4636
    assert moved[:, torch.as_tensor(body)].max() < LIMIT_M


def test_identity_labels_are_symmetric_pairs_or_unsided():
    for name, targets in spaces.IDENTITY_ANNY_LABELS.items():
        assert targets in ((name,), (f"l-{name}", f"r-{name}"))
    assert len(set(IDENTITY_LABELS)) == len(IDENTITY_LABELS)
