"""Shared fixtures: one body model per session (the Anny cache is built once, ~1.5 min, on the
first run and reused from <repo>/.cache/anny afterwards)."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")


@pytest.fixture(scope="session")
def body():
    from model.body import BodyModel

    return BodyModel()


@pytest.fixture(scope="session")
def body64():
    """float64 evaluation, for round-trip precision checks."""
    from model.body import BodyModel

    return BodyModel(dtype=torch.float64)


@pytest.fixture(scope="session")
def mean_rest(body64):
    out = body64.mean_body()
    return out.vertices[0].numpy(), out.joints[0].numpy()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
