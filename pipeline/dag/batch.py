"""Running a batch of samples of one batched stage (`Stage.batch_size(cfg) > 1`) as one task, e.g.
the worlds of one Newton model on a GPU, while every sample keeps its own artifact, manifest,
metrics and failure record.

Batches are fixed chunks of the stage's planned samples (`plan_batches`), so which samples share a
batch does not depend on machine load or on what finished first; a batch runs the members of its
chunk that are not complete yet. Each member is committed as soon as its outcome is final (when
the attempt that ran it returns), so a killed batch loses only the members of its attempt in
flight, and a rerun redoes only the members without an artifact. Retries are per
member: the members whose attempt failed (or was rejected, with `retry_rejected`) run again
together at the next attempt, with that attempt's settings. One member's failure never fails the
others; only an error of the batch as a whole (the stage's `run_batch` raising, or an isolated
child dying) fails every member of that attempt.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import shutil
import time
import traceback
from pathlib import Path
from typing import Any

from .execute import (TaskResult, TaskSpec, Tries, _close_log, _die_with_parent, _gather_inputs, _granted_resources,
                      _open_log, prepare, run_isolated, spec_from_job, task_job)
from .stage import Context, Rejected, TimedOut
from .store import Store


def plan_batches(samples: list, size: int) -> list[list]:
    """Fixed chunks of `size` of a stage's planned samples, in plan order."""
    return [samples[i:i + size] for i in range(0, len(samples), max(1, size))]


def outcome_of(value: Any) -> dict[str, Any]:
    """An attempt outcome from what `run_batch` gave for one sample: metrics, or an exception."""
    if isinstance(value, Rejected):
        return {"status": "rejected", "reason": value.reason, "metrics": value.metrics, "final": value.final}
    if isinstance(value, TimedOut):
        return {"status": "timeout", "reason": str(value)}
    if isinstance(value, BaseException):
        return {"status": "error", "reason": f"{type(value).__name__}: {value}",
                "traceback": "".join(traceback.format_exception(value))}
    try:
        json.dumps(value, allow_nan=False)  # metrics must be JSON data: fail here, not at commit
    except (TypeError, ValueError) as exc:
        return {"status": "error", "reason": f"metrics are not JSON data: {exc}", "traceback": ""}
    return {"status": "ok", "metrics": value}


def attempt_batch_in_process(specs: list[TaskSpec], inputs: list[dict], out_dirs: list[Path], attempt: int,
                             logs: list[logging.Logger], deadline: float | None) -> list[dict[str, Any]]:
    """One attempt of every member here: the stage's `run_batch`; per member its outcome."""
    resources = _granted_resources()
    ctxs = [Context(stage=s.stage, sample=s.sample, out_dir=o, log=g, device=s.device, resources=resources,
                    attempt=attempt, seed=s.seed, deadline=deadline, cache_dir=s.cache_dir)
            for s, o, g in zip(specs, out_dirs, logs)]
    stage = specs[0].kind()
    try:
        values = stage.run_batch(stage.config_for_attempt(specs[0].config, attempt), inputs, ctxs)
        if len(values) != len(specs):
            raise RuntimeError(f"run_batch returned {len(values)} results for {len(specs)} samples")
    except TimedOut as exc:
        return [{"status": "timeout", "reason": str(exc)}] * len(specs)
    except Exception as exc:  # the batch as a whole failed
        if len(specs) == 1:
            return [outcome_of(exc)]
        # One member's input can raise for the whole batch (a simulator model that will not build
        # from it): run every member again alone, so that only those that fail alone fail. A
        # member's result does not depend on its batch, so what the others get is what they
        # would have got together.
        for log in logs:
            log.warning("the batch of %d failed (%s: %s); each member runs alone", len(specs), type(exc).__name__, exc)
        outcomes = []
        for spec, inp, out_dir, log in zip(specs, inputs, out_dirs, logs):
            shutil.rmtree(out_dir, ignore_errors=True)  # what the failed batch left there
            out_dir.mkdir(parents=True)
            outcomes += attempt_batch_in_process([spec], [inp], [out_dir], attempt, [log], deadline)
        return outcomes
    return [outcome_of(v) for v in values]


def _attempt_isolated_batch(specs: list[TaskSpec], out_dirs: list[Path], log_files: list[Path], attempt: int,
                            deadline: float | None) -> list[dict[str, Any]]:
    members = [{"sample": {"id": s.sample.id, "inputs": {k: list(v) for k, v in s.sample.inputs.items()},
                           "params": s.sample.params},
                "key": s.key, "upstream": [dataclasses.asdict(r) for r in s.upstream], "out_dir": str(o), "log_file": str(f)}
               for s, o, f in zip(specs, out_dirs, log_files)]
    result = run_isolated({**task_job(specs[0], attempt), "members": members}, specs[0].stage, deadline)
    return result["outcomes"] if "outcomes" in result else [result] * len(specs)


def isolated_batch_main(job_path: str) -> None:
    """Entry of `python -m pipeline.dag.isolated JOB` for a batch: one attempt of every member in
    this fresh process, their outcomes written as {"outcomes": [...]}."""
    job = json.loads(Path(job_path).read_text())
    _die_with_parent(job["parent"])
    deadline = None if job["time_left"] is None else time.monotonic() + job["time_left"]
    specs = [spec_from_job(job, m) for m in job["members"]]
    store = Store(job["root"])
    logs = [_open_log(sp, Path(m["log_file"])) for sp, m in zip(specs, job["members"])]
    outcomes = attempt_batch_in_process(specs, [_gather_inputs(store, sp)[0] for sp in specs],
                                        [Path(m["out_dir"]) for m in job["members"]], job["attempt"], logs, deadline)
    Path(job["result"]).write_text(json.dumps({"outcomes": outcomes}, allow_nan=False))


def run_batch_task(specs: tuple[TaskSpec, ...], *_upstream_results: Any) -> list[TaskResult]:
    """Run a batch (the dask task): per member, in order, its TaskResult (cached and skipped members
    are reported without running). Upstream results only order tasks; the store is the truth."""
    store = Store(specs[0].root)
    results: list[TaskResult | None] = [None] * len(specs)
    pending: list[tuple[int, TaskSpec, dict, Tries, Path]] = []
    for i, spec in enumerate(specs):
        ready = prepare(store, spec)
        if isinstance(ready, TaskResult):
            results[i] = ready
            continue
        inputs, missing, replace = ready
        log_file = store.log_path(spec.stage, spec.key)
        pending.append((i, spec, inputs, Tries(spec, missing, replace, _open_log(spec, log_file)), log_file))
    logs = [t.log for *_, t, _ in pending]
    try:
        for attempt in range(specs[0].retries + 1):
            if not pending:
                break
            out_dirs = [store.new_temp_dir(s.stage, s.key) for _, s, *_ in pending]
            t0 = time.perf_counter()
            timeout = specs[0].timeout_s
            # the safety net of a batch: one sample's, per member (a CPU steps the worlds one by one)
            deadline = None if timeout is None else time.monotonic() + timeout * len(pending)
            if specs[0].kind.isolate:
                outcomes = _attempt_isolated_batch([p[1] for p in pending], out_dirs, [p[4] for p in pending],
                                                   attempt, deadline)
            else:
                outcomes = attempt_batch_in_process([p[1] for p in pending], [p[2] for p in pending], out_dirs,
                                                    attempt, [p[3].log for p in pending], deadline)
            seconds = time.perf_counter() - t0
            still = []
            for member, outcome, out_dir in zip(pending, outcomes, out_dirs):
                res = member[3].conclude(store, outcome, attempt, out_dir, seconds)
                if res is None:
                    still.append(member)
                else:
                    results[member[0]] = res
            pending = still
    finally:
        for log in logs:
            _close_log(log)
    return [r for r in results if r is not None]


__all__ = ["attempt_batch_in_process", "isolated_batch_main", "outcome_of", "plan_batches", "run_batch_task"]
