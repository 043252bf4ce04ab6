"""`nabc data gc`: what no current key references is listed, then removed with --yes; complete
current samples are never touched (a rerun after gc recomputes nothing), the store's run lock
is held, and a shared root keeps every listed workflow's samples."""
from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.runner import run_lock

from .test_runs import chain, executed
from .conftest import trace_counts

runner = CliRunner()
QUIET = RunOptions(progress=False)


def _store_files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def test_gc_lists_then_removes_only_unreferenced_entries(tmp_path, client):
    old, trace = chain(tmp_path, offset=0.0, name_suffix="")
    run_workflow(load_workflow(old), QUIET, client=client)
    new, _ = chain(tmp_path, offset=1.0, name_suffix="_new")  # square and total get new keys
    run_workflow(load_workflow(new), QUIET, client=client)
    root = tmp_path / "store"
    (root / "square" / "_tmp" / "deadbeef.123").mkdir(parents=True)  # a killed run's temp folder
    (root / "renamed_stage" / "k1").mkdir(parents=True)  # a stage no workflow defines any more
    before = _store_files(root)

    listed = runner.invoke(app, ["data", "gc", str(new)])
    assert listed.exit_code == 0, listed.output
    lines = listed.output.splitlines()
    assert sum(line.startswith("sample") for line in lines) == 5  # 4 old squares, 1 old total
    assert any(line.startswith("temp") for line in lines) and any(line.startswith("stage") for line in lines)
    assert "rerun with --yes" in lines[-1] and _store_files(root) == before  # listing removes nothing

    # both workflows given: the old one's samples are current for it, so only temp and stage remain
    both = runner.invoke(app, ["data", "gc", str(old), str(new)])
    assert both.exit_code == 0 and not any(line.startswith("sample") for line in both.output.splitlines())

    removed = runner.invoke(app, ["data", "gc", str(new), "--yes"])
    assert removed.exit_code == 0 and "removed 7 entries" in removed.output, removed.output
    assert not (root / "renamed_stage").exists() and not any((root / "square" / "_tmp").iterdir())
    snap = trace_counts(trace)
    report = run_workflow(load_workflow(new), QUIET, client=client)  # nothing current was touched
    assert executed(trace, snap) == {"numbers": 0, "square": 0, "total": 0}
    assert report["stages"]["square"]["cached"] == 4
    again = runner.invoke(app, ["data", "gc", str(new)])
    assert "nothing to collect" in again.output


def test_gc_waits_for_no_run(tmp_path, client):
    wf, _ = chain(tmp_path)
    run_workflow(load_workflow(wf), QUIET, client=client)
    with run_lock(tmp_path / "store"):
        res = runner.invoke(app, ["data", "gc", str(wf), "--yes"])
    assert res.exit_code == 2 and "another nabc run is using" in res.output
