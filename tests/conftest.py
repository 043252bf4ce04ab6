"""Shared test set-up: the repo root on PYTHONPATH so that dask workers and subprocesses import
the test-only stages, and the session's body models (`body_model`, `body_model64`; the one
loader is tests/body_models.py). Workflow files: tests/workflows.py."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


#: The project's required dependencies (pyproject.toml), by import name. A missing one fails the
#: test run at start, naming it: a broken install must not pass as skipped tests. Only what is
#: truly optional may skip (a GPU, openssl for a test certificate).
REQUIRED = ("torch", "numpy", "dask", "distributed", "typer", "tqdm", "anny", "roma", "scipy", "igl", "trimesh", "pymeshlab", "PIL",
            "warp", "newton", "safetensors", "bpy")
#: What the gpu-marked tests need (`NABC_TEST_PROFILE=gpu`, the GPU machine: Python 3.12, no
#: Blender, the README's GPU wheels): everything but bpy and the CLI's and the DAG's packages.
REQUIRED_GPU = ("torch", "numpy", "anny", "roma", "scipy", "igl", "warp", "newton", "safetensors")


def pytest_sessionstart(session):
    import importlib.util

    profile = os.environ.get("NABC_TEST_PROFILE", "full")
    profiles = {"full": REQUIRED, "gpu": REQUIRED_GPU}  # read here: a test may change REQUIRED
    if profile not in profiles:
        raise pytest.UsageError(f"NABC_TEST_PROFILE={profile!r}: the profiles are {', '.join(profiles)}")
    missing = [name for name in profiles[profile] if importlib.util.find_spec(name) is None]
    if missing:
        raise pytest.UsageError(f"required dependencies missing: {', '.join(missing)} ({profile} profile); set up the "
                                f"environment with `bash dev.sh setup` (see README; on the GPU machine the README's GPU "
                                f"wheels), tests do not skip what the project needs")
    if profile == "gpu":
        import torch

        if not torch.cuda.is_available():
            raise pytest.UsageError("NABC_TEST_PROFILE=gpu needs CUDA (torch.cuda.is_available() is False)")


@pytest.fixture(scope="session")
def body_model():
    """The body model (Anny, float32, CPU), one per test session."""
    from tests import body_models

    return body_models.float32()


@pytest.fixture(scope="session")
def body_model64():
    """The body model evaluated in float64, one per test session."""
    from tests import body_models

    return body_models.float64()
