"""A body that feeds a stored result has the same bytes whatever the caller's torch thread count
(model.body.threads): a drape on bodies 6e-8 m apart ended 2.4 cm apart."""
from __future__ import annotations

import numpy as np
import torch

from pipeline.bodies.artifact import mean_body


def _at_threads(n: int, fn):
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        return fn()
    finally:
        torch.set_num_threads(before)


def test_the_mean_body_does_not_depend_on_the_thread_count(body_model):
    one = _at_threads(1, lambda: mean_body(body_model))
    two = _at_threads(2, lambda: mean_body(body_model))
    np.testing.assert_array_equal(one.vertices, two.vertices)
    np.testing.assert_array_equal(one.joints, two.joints)


def test_one_torch_thread_restores_the_callers_count():
    from model.body.threads import one_torch_thread

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with one_torch_thread():
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
