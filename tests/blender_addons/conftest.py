"""The add-on's tests: the extension .zip, built once per test session."""
from __future__ import annotations

import pytest

from pipeline.blender.addon_package import build_addon_zip


@pytest.fixture(scope="session")
def addon_zip(tmp_path_factory):
    """The installable extension package, as `nabc blender build-addon` writes it."""
    return build_addon_zip(tmp_path_factory.mktemp("dist"))
