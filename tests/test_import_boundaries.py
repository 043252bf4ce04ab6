"""Import boundaries: what importing a light part of the project pulls in, each in a fresh
interpreter. Loading a workflow (`--dry-run`, `nabc data stages`) must not import torch, warp or
the simulator; the engine must not import the product; the shared core imports neither top
package; each package facade loads its heavy modules only when they are used."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "warp", "newton", "igl", "scipy", "dask", "distributed", "anny", "roma", "PIL", "safetensors")


def _modules_after(code: str) -> set[str]:
    """sys.modules after running `code` in a fresh interpreter (top-level names and project modules)."""
    probe = f"{code}\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("code, forbidden", [
    ("from pipeline.dag import load_workflow; load_workflow('workflows/demo.toml')", HEAVY),
    ("from pipeline.dag.workflow import import_stage_modules; import_stage_modules()", HEAVY),
    ("import pipeline.sim, pipeline.sim.config; pipeline.sim.DrapeConfig()", ("warp", "newton", "torch", "igl")),
    ("import pipeline.patterns; pipeline.patterns.GARMENT_TYPES", ("torch", "warp", "scipy")),
    ("import pipeline.canon, pipeline.canon.config; pipeline.canon.CanonConfig()", ("torch", "scipy", "warp")),
    ("import pipeline.fields; pipeline.fields.UdfMix()", ("torch", "warp")),
    ("import pipeline.shards", ("torch",)),
    ("import model.body.spaces, model.body.poses", ("torch", "anny")),
], ids=["load-workflow", "stage-registry", "sim-config", "patterns", "canon-config", "fields-config", "shards",
        "body-spaces"])
def test_light_imports_stay_light(code, forbidden):
    loaded = _modules_after(code)
    assert not [m for m in forbidden if m in loaded], f"{code!r} imported {[m for m in forbidden if m in loaded]}"


def test_the_engine_imports_no_product_module():
    loaded = _modules_after("import pipeline.dag, pipeline.dag.runner, pipeline.dag.workflow")
    product = sorted(m for m in loaded if m.startswith("pipeline.") and not m.startswith("pipeline.dag"))
    assert not product and "model" not in loaded, product


def test_the_core_imports_neither_top_package():
    loaded = _modules_after("import core, core.lazy")
    assert not [m for m in loaded if m.split(".")[0] in ("pipeline", "model")]


def test_a_lazy_facade_loads_a_name_on_first_use_only():
    loaded = _modules_after("import pipeline.fields")
    assert "pipeline.fields.query" not in loaded
    loaded = _modules_after("import pipeline.fields; pipeline.fields.MeshQuery")
    assert "pipeline.fields.query" in loaded and "torch" in loaded
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        import pipeline.fields
        pipeline.fields.Nope  # noqa: B018
