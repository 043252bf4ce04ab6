"""Run reports and store status: JSON data plus a human summary table."""
from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from .plan import Plan, PlannedSample, is_complete, make_plan
from .store import Artifact, Store, write_json_atomic
from .workflow import Workflow

COLUMNS = ("total", "cached", "ok", "rejected", "failed", "skipped")


def build_report(wf: Workflow, plan: Plan, cached: list, results: list, seconds: float,
                 dry_run: bool = False, todo: list[PlannedSample] | None = None) -> dict[str, Any]:
    stages: dict[str, dict[str, Any]] = {}
    for stage, planned in plan.samples.items():
        stages[stage] = {c: 0 for c in COLUMNS} | {"total": len(planned), "seconds": 0.0}
        if dry_run:
            stages[stage]["to_run"] = sum(1 for p in todo or [] if p.stage == stage)
    problems = []
    for r in list(cached) + list(results):
        row = stages[r.stage]
        row[r.status] += 1
        row["seconds"] = round(row["seconds"] + r.seconds, 3)
        if r.status in ("failed", "rejected", "skipped"):
            problems.append({"stage": r.stage, "sample": r.sample_id, "status": r.status, "reason": r.reason,
                             "key": r.key})
    return {"workflow": str(wf.path), "name": wf.run.name, "root": str(Path(wf.run.root).resolve()),
            "seed": wf.run.seed, "dry_run": dry_run, "seconds": round(seconds, 3),
            "finished": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "stages": stages, "problems": problems}


def summary_text(report: dict[str, Any]) -> str:
    """The report as a table a person reads at the end of a run."""
    kind = "dry run" if report["dry_run"] else "run"
    lines = [f"{kind} '{report['name']}' ({report['workflow']}) -> {report['root']}  {report['seconds']:.1f} s"]
    cols = COLUMNS + (("to_run",) if report["dry_run"] else ("seconds",))
    width = max([len(s) for s in report["stages"]] + [5])
    lines.append(f"{'stage':<{width}}  " + "  ".join(f"{c:>8}" for c in cols))
    for stage, row in report["stages"].items():
        lines.append(f"{stage:<{width}}  " + "  ".join(f"{row.get(c, 0):>8}" for c in cols))
    if report["problems"]:
        lines.append(f"{len(report['problems'])} sample(s) not ok:")
        for p in report["problems"][:20]:
            lines.append(f"  {p['status']:>8} {p['stage']}/{p['sample']}: {p['reason']}")
        if len(report["problems"]) > 20:
            lines.append(f"  ... {len(report['problems']) - 20} more in the JSON report")
    return "\n".join(lines)


def write_report(root: Path, report: dict[str, Any]) -> Path:
    """Write `<root>/_runs/<time>.json` and `.txt`, and `latest.json`; returns the JSON path."""
    runs = root / "_runs"
    runs.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
    path = runs / f"{stamp}.json"
    write_json_atomic(path, report)
    write_json_atomic(runs / "latest.json", report)
    (runs / f"{stamp}.txt").write_text(summary_text(report) + "\n")
    return path


def store_status(wf: Workflow) -> dict[str, Any]:
    """Per stage: how many samples are complete, rejected, failed (with reasons) and pending."""
    plan = make_plan(wf)
    store = Store(wf.root)
    stages, failures = {}, []
    for stage, planned in plan.samples.items():
        row = {"total": len(planned), "complete": 0, "rejected": 0, "failed": 0, "pending": 0}
        for p in planned:
            art = is_complete(store, p, failed_inputs_stale=False)
            if art is not None:
                row["complete" if art.ok else "rejected"] += 1
                if not art.ok:
                    failures.append({"stage": stage, "sample": p.sample.id, "status": "rejected",
                                     "reason": art.manifest.get("reason", ""), "path": str(art.path)})
                continue
            record = store.load_failure(stage, p.key)
            if record is not None:
                row["failed"] += 1
                failures.append({"stage": stage, "sample": p.sample.id, "status": "failed",
                                 "reason": record.get("reason", ""), "path": str(store.failure_path(stage, p.key))})
            else:
                row["pending"] += 1
        stages[stage] = row
    return {"workflow": str(wf.path), "root": str(store.root), "stages": stages, "problems": failures}


def stage_outputs(wf: Workflow, stage: str) -> list[Artifact]:
    """The complete, current, ok artifacts of one stage of a workflow (its finished outputs)."""
    if stage not in wf.stages:
        raise KeyError(f"{wf.path}: no stage {stage!r}; stages: {', '.join(wf.order)}")
    plan = make_plan(wf)  # keys need the whole upstream plan
    store = Store(wf.root)
    arts = [is_complete(store, p, failed_inputs_stale=False) for p in plan.samples[stage]]
    return [a for a in arts if a is not None and a.ok]


def status_text(status: dict[str, Any]) -> str:
    cols = ("total", "complete", "rejected", "failed", "pending")
    width = max([len(s) for s in status["stages"]] + [5])
    lines = [f"status of {status['workflow']} in {status['root']}",
             f"{'stage':<{width}}  " + "  ".join(f"{c:>8}" for c in cols)]
    for stage, row in status["stages"].items():
        lines.append(f"{stage:<{width}}  " + "  ".join(f"{row[c]:>8}" for c in cols))
    for p in status["problems"][:30]:
        lines.append(f"  {p['status']:>8} {p['stage']}/{p['sample']}: {p['reason']}  ({p['path']})")
    if len(status["problems"]) > 30:
        lines.append(f"  ... {len(status['problems']) - 30} more (nabc data status --json)")
    return "\n".join(lines)
