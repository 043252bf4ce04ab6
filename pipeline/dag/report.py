"""Run reports and store status: JSON data plus a human summary table.

A run fails (`report["ok"]` False, `nabc data run` exits 1) when, among the stages it ran, one
with planned samples ends with fewer usable ones (ok, or an ok artifact from before) than it
needs, at least one or its `min_usable` fraction, or when any sample hit the wall-clock safety
net (timed out: retryable, so the dataset is not finished). See `run_errors`.
"""
from __future__ import annotations

import datetime as dt
import math
from pathlib import Path
from typing import Any

from core.files import write_json_atomic

from .plan import Plan, PlannedSample, is_complete, make_plan
from .store import Artifact, Store
from .workflow import Workflow

COLUMNS = ("total", "cached", "ok", "rejected", "failed", "timed_out", "skipped")
TIMEOUT_HINT = "retryable: rerun `nabc data run` to retry; if the machine is just busy, raise the stage's timeout_s"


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
        row["timed_out" if r.timed_out else r.status] += 1  # failed and timed_out are disjoint
        row["seconds"] = round(row["seconds"] + r.seconds, 3)
        if r.status in ("failed", "rejected", "skipped"):
            problems.append({"stage": r.stage, "sample": r.sample_id, "status": r.status, "reason": r.reason,
                             "key": r.key, "timed_out": r.timed_out, "retryable": r.timed_out})
    errors = [] if dry_run else run_errors(wf, plan, list(cached) + list(results))
    return {"workflow": str(wf.path), "name": wf.run.name, "root": str(Path(wf.run.root).resolve()),
            "seed": wf.run.seed, "dry_run": dry_run, "seconds": round(seconds, 3),
            "finished": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "stages": stages, "problems": problems, "ok": not errors, "errors": errors}


def needed_usable(min_usable: float | None, planned: int) -> int:
    """Usable samples a stage of `planned` samples needs: its min_usable fraction, else one."""
    if planned == 0:
        return 0
    if min_usable is None:
        return 1
    return math.ceil(min_usable * planned - 1e-9)  # 0.5 of 4 is 2, not 3 by rounding error


def run_errors(wf: Workflow, plan: Plan, results: list) -> list[str]:
    """Why the run failed, one message per cause (empty: it did not). See the module docstring."""
    by_stage: dict[str, list] = {}
    for r in results:
        by_stage.setdefault(r.stage, []).append(r)
    errors = []
    for stage, planned in plan.samples.items():
        order = {p.sample.id: k for k, p in enumerate(planned)}  # reasons in plan order, not finishing order
        rows = sorted(by_stage.get(stage, []), key=lambda r: order.get(r.sample_id, len(order)))
        usable = sum(1 for r in rows if r.usable)
        min_usable = wf.stages[stage].min_usable
        need = needed_usable(min_usable, len(planned))
        if usable < need:
            errors.append(_unusable_message(stage, len(planned), usable, need, min_usable, rows))
    timed = [r for r in results if r.timed_out]
    if timed:
        names = ", ".join(f"{r.stage}/{r.sample_id}" for r in timed[:5]) + (" ..." if len(timed) > 5 else "")
        stages = ", ".join(sorted({f"[stages.{r.stage}]" for r in timed}))
        errors.append(f"{len(timed)} sample(s) timed out (wall-clock safety net, retryable): {names}; rerun "
                      f"`nabc data run {wf.path}` to retry them, or raise timeout_s in {stages} if the machine "
                      "is just busy")
    return errors


def _unusable_message(stage: str, total: int, usable: int, need: int, min_usable: float | None,
                      rows: list) -> str:
    """e.g. 'drape: 0 of 4 samples usable (at least 1 needed): 4 rejected; first: a: gate ...; see ...'."""
    def label(r) -> str:
        if r.timed_out:
            return "timed out"
        return "rejected" if r.status == "cached" else r.status  # a cached unusable sample is a rejected one

    bad = [r for r in rows if not r.usable]
    counts: dict[str, int] = {}
    for r in bad:
        counts[label(r)] = counts.get(label(r), 0) + 1
    rule = f"min_usable = {min_usable:g}: {need}" if min_usable is not None else "at least 1"
    first = "; ".join(f"{r.sample_id} {label(r)}: {r.reason[:160]}" for r in bad[:3])
    return (f"{stage}: {usable} of {total} samples usable ({rule} needed): "
            f"{', '.join(f'{n} {k}' for k, n in counts.items())}; first: {first}; "
            f"see `nabc data status` for every reason")


def summary_text(report: dict[str, Any]) -> str:
    """The report as a table a person reads at the end of a run."""
    kind = "dry run" if report["dry_run"] else "run"
    lines = [f"{kind} '{report['name']}' ({report['workflow']}) -> {report['root']}  {report['seconds']:.1f} s"]
    cols = COLUMNS + (("to_run",) if report["dry_run"] else ("seconds",))
    width = max([len(s) for s in report["stages"]] + [5])
    lines.append(f"{'stage':<{width}}  " + "  ".join(f"{c:>9}" for c in cols))
    for stage, row in report["stages"].items():
        lines.append(f"{stage:<{width}}  " + "  ".join(f"{row.get(c, 0):>9}" for c in cols))
    timed = [p for p in report["problems"] if p.get("timed_out")]
    other = [p for p in report["problems"] if not p.get("timed_out")]
    if timed:
        lines.append(f"{len(timed)} sample(s) timed out ({TIMEOUT_HINT}):")
        lines += [f"  timed out {p['stage']}/{p['sample']}: {p['reason']}" for p in timed[:20]]
    if other:
        lines.append(f"{len(other)} sample(s) not ok:")
        lines += [f"  {p['status']:>8} {p['stage']}/{p['sample']}: {p['reason']}" for p in other[:20]]
    if len(timed) > 20 or len(other) > 20:
        lines.append("  ... more in the JSON report")
    return "\n".join(lines)


def errors_text(report: dict[str, Any]) -> str:
    """The reasons a run failed, for the end of its output ('' if it did not)."""
    if not report.get("errors"):
        return ""
    return "\n".join(["run FAILED:"] + [f"  {e}" for e in report["errors"]])


def write_report(root: Path, report: dict[str, Any]) -> Path:
    """Write `<root>/_runs/<time>.json` and `.txt`, and `latest.json`; returns the JSON path."""
    runs = root / "_runs"
    runs.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S.%fZ")
    path = runs / f"{stamp}.json"
    write_json_atomic(path, report)
    write_json_atomic(runs / "latest.json", report)
    (runs / f"{stamp}.txt").write_text("\n".join(filter(None, [summary_text(report), errors_text(report)])) + "\n")
    return path


def store_status(wf: Workflow) -> dict[str, Any]:
    """Per stage: how many samples are complete, rejected, failed (with reasons) and pending."""
    plan = make_plan(wf)
    store = Store(wf.root)
    stages, failures = {}, []
    for stage, planned in plan.samples.items():
        row = {"total": len(planned), "complete": 0, "rejected": 0, "failed": 0, "timed_out": 0, "pending": 0}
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
                timed_out = bool(record.get("timed_out"))
                row["timed_out" if timed_out else "failed"] += 1
                failures.append({"stage": stage, "sample": p.sample.id, "status": "failed", "timed_out": timed_out,
                                 "retryable": bool(record.get("retryable")), "reason": record.get("reason", ""),
                                 "path": str(store.failure_path(stage, p.key))})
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
    cols = ("total", "complete", "rejected", "failed", "timed_out", "pending")
    width = max([len(s) for s in status["stages"]] + [5])
    lines = [f"status of {status['workflow']} in {status['root']}",
             f"{'stage':<{width}}  " + "  ".join(f"{c:>9}" for c in cols)]
    for stage, row in status["stages"].items():
        lines.append(f"{stage:<{width}}  " + "  ".join(f"{row.get(c, 0):>9}" for c in cols))
    for p in status["problems"][:30]:
        label = "timed out" if p.get("timed_out") else p["status"]
        lines.append(f"  {label:>9} {p['stage']}/{p['sample']}: {p['reason']}  ({p['path']})")
    if any(p.get("timed_out") for p in status["problems"]):
        lines.append(f"  timed out (retryable) samples: {TIMEOUT_HINT}")
    if len(status["problems"]) > 30:
        lines.append(f"  ... {len(status['problems']) - 30} more (nabc data status --json)")
    return "\n".join(lines)
