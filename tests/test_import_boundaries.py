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
    ("import core.shards, pipeline.shards", ("torch",)),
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


def _imported_top_packages(folder: str) -> dict[str, set[str]]:
    """{file: top-level packages it imports anywhere (module level or inside functions)} for the
    Python files below `folder` (static, so lazy imports count too)."""
    import ast

    out = {}
    for path in sorted((REPO / folder).rglob("*.py")):
        tops = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                tops |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops.add(node.module.split(".")[0])
        out[str(path.relative_to(REPO))] = tops
    return out


@pytest.mark.parametrize("folder, forbidden", [("model", {"pipeline"}), ("core", {"pipeline", "model"})])
def test_packages_depend_only_downward(folder, forbidden):
    # core <- model <- pipeline: the model stands alone (it reads shards through core.shards) and
    # the core below both imports neither
    bad = {f: sorted(t & forbidden) for f, t in _imported_top_packages(folder).items() if t & forbidden}
    assert not bad, bad


def _project_import_graph() -> dict[str, set[str]]:
    """{module: project modules it imports, at module level or inside functions}; a package's
    own facade is not an edge of its submodules (importing pkg.sub initialises pkg first anyway)."""
    import ast

    files = {}
    for top in ("core", "model", "pipeline"):
        for path in (REPO / top).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            edges |= {t for t in targets if t in files and t != name and not name.startswith(t + ".")}
        graph[name] = edges
    return graph


def test_the_project_import_graph_has_no_cycle():
    graph, state, cycles = _project_import_graph(), {}, []

    def visit(node: str, trail: list[str]) -> None:
        state[node] = "active"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "active":
                cycles.append(trail[trail.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles
