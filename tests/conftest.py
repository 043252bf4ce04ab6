"""Shared test set-up: the repo root on PYTHONPATH so that dask workers and subprocesses import
the test-only stages, and helpers to write workflow files."""
from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
