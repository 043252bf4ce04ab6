"""Shared fixtures of the body tests: `body` and `body64` are the root conftest's session body
models under the names these tests use."""
from __future__ import annotations

import numpy as np
import pytest



@pytest.fixture(scope="session")
def body(body_model):
    return body_model


@pytest.fixture(scope="session")
def body64(body_model64):
    """float64 evaluation, for round-trip precision checks."""
    return body_model64


@pytest.fixture(scope="session")
def mean_rest(body64):
    out = body64.mean_body()
    return out.vertices[0].numpy(), out.joints[0].numpy()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
