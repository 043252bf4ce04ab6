"""Shared real inputs of the field-sample tests: the Anny mean body and a pencil skirt made for it."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def mean_body():
    from tests.pipeline.canon.helpers import body

    return body()


@pytest.fixture(scope="module")
def skirt():
    from tests.pipeline.canon.helpers import garment

    return garment((("type", "skirt"), ("style", "pencil")))
