"""The shipped workflow files load, validate and plan (no work runs)."""
from __future__ import annotations

from pathlib import Path

from pipeline.dag import RunOptions, load_workflow, run_workflow

WORKFLOWS = Path(__file__).resolve().parents[1] / "workflows"


def test_demo_plans_every_stage():
    wf = load_workflow(WORKFLOWS / "demo.toml")
    assert wf.order == ("bodies", "patterns", "drape", "pose", "canon", "rig", "fields", "shards", "train")


def test_dressup_dry_run_lists_task_counts(tmp_path):
    import dataclasses

    wf = load_workflow(WORKFLOWS / "dressup.toml")
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    report = run_workflow(wf, RunOptions(progress=False, dry_run=True))
    counts = {s: r["to_run"] for s, r in report["stages"].items()}
    assert counts == {"bodies": 60, "patterns": 600, "drape": 600, "pose": 600, "canon": 600, "fields": 660,
                      "shards": 1}
    assert not (tmp_path / "store").exists()


def test_gpu_small_plans_and_batches_its_drapes(tmp_path):
    import dataclasses

    wf = load_workflow(WORKFLOWS / "gpu_small.toml")
    assert wf.stages["drape"].config.batch_size == 16
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    report = run_workflow(wf, RunOptions(progress=False, dry_run=True))
    counts = {s: r["to_run"] for s, r in report["stages"].items()}
    assert counts == {"bodies": 4, "patterns": 16, "drape": 16, "pose": 16, "canon": 16, "fields": 20, "shards": 1}
