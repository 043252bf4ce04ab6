"""Running one sample on a worker: inputs, retries, isolation, commit, failure records.

`run_task` never raises for a stage's own error: the error becomes a failure record and a result,
so one bad sample never stops a run. It is idempotent: a task that dask reschedules after a worker
died finds its committed artifact and returns at once.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from importlib import metadata
from pathlib import Path
from typing import Any

from .config import build_config, config_to_data
from .keys import rng_for
from .plan import UpstreamRef, is_current
from .stage import Context, Rejected, Sample, Stage
from .store import Artifact, Store

_VERSIONS: dict[str, str] = {}


def dependency_versions(names: tuple[str, ...]) -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for n in names:
        if n not in _VERSIONS:
            try:
                _VERSIONS[n] = metadata.version(n)
            except metadata.PackageNotFoundError:
                _VERSIONS[n] = "not installed"
        out[n] = _VERSIONS[n]
    return out


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """Everything a worker needs to run one sample (picklable, no open handles)."""

    root: str
    stage: str
    kind: type[Stage]
    config: Any
    sample: Sample
    key: str
    upstream: tuple[UpstreamRef, ...]
    seed: int
    device: str
    retries: int
    force: bool
    modules: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class TaskResult:
    stage: str
    sample_id: str
    key: str
    status: str  # ok | rejected | failed | skipped | cached
    seconds: float = 0.0
    reason: str = ""
    metrics: dict[str, Any] = dataclasses.field(default_factory=dict)


def _granted_resources() -> dict[str, float]:
    try:
        from distributed import get_worker

        w = get_worker()
        return {"threads": float(w.state.nthreads), **{k: float(v) for k, v in w.state.total_resources.items()}}
    except (ImportError, ValueError):
        return {"threads": float(os.cpu_count() or 1)}


def _gather_inputs(store: Store, spec: TaskSpec) -> tuple[dict[str, list[Artifact]], list[UpstreamRef]]:
    inputs: dict[str, list[Artifact]] = {slot: [] for slot in spec.kind.inputs}
    missing = []
    for ref in spec.upstream:
        art = store.load(ref.stage, ref.key)
        if art is None or not art.ok:
            missing.append(ref)
        else:
            inputs[ref.slot].append(art)
    return inputs, missing


def _attempt_in_process(spec: TaskSpec, inputs: dict[str, list[Artifact]], out_dir: Path,
                        attempt: int, log: logging.Logger) -> dict[str, Any]:
    """Run the stage once here; returns {'status': ok|rejected|error, ...}."""
    ctx = Context(stage=spec.stage, sample=spec.sample, rng=rng_for(spec.seed, spec.stage, spec.sample.id),
                  out_dir=out_dir, log=log, device=spec.device, resources=_granted_resources(), attempt=attempt,
                  seed=spec.seed)
    try:
        metrics = spec.kind().run(spec.config, inputs, ctx) or {}
        json.dumps(metrics, allow_nan=False)  # metrics must be JSON data: fail here, not at commit
        return {"status": "ok", "metrics": metrics}
    except Rejected as rej:
        return {"status": "rejected", "reason": rej.reason, "metrics": rej.metrics}
    except Exception as exc:  # a stage's bug or bad input: record it, the run goes on
        return {"status": "error", "reason": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    finally:
        scratch = out_dir.with_name(out_dir.name + ".scratch")
        if scratch.exists():
            shutil.rmtree(scratch, ignore_errors=True)


def _attempt_isolated(spec: TaskSpec, out_dir: Path, attempt: int, log_file: Path) -> dict[str, Any]:
    """Run the stage once in a fresh Python process; a crash there is a failure here, not a dead worker."""
    with tempfile.TemporaryDirectory(prefix=f"nabc-iso-{spec.stage}-") as tmp:
        job = Path(tmp) / "job.json"
        result = Path(tmp) / "result.json"
        job.write_text(json.dumps({
            "root": spec.root, "stage": spec.stage, "kind": spec.kind.name, "modules": list(spec.modules),
            "config": config_to_data(spec.config), "sample": dataclasses.asdict(spec.sample),
            "key": spec.key, "upstream": [dataclasses.asdict(r) for r in spec.upstream], "seed": spec.seed,
            "device": spec.device, "out_dir": str(out_dir), "attempt": attempt,
            "log_file": str(log_file), "result": str(result)}))
        # the child sees the modules this worker sees (plugins included), whatever launched the worker
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        proc = subprocess.run([sys.executable, "-m", "pipeline.dag.isolated", str(job)],
                              capture_output=True, text=True, env=env)
        if result.is_file():
            return json.loads(result.read_text())
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
        return {"status": "error", "reason": f"isolated process died ({how})",
                "traceback": proc.stderr[-4000:]}


def isolated_main(job_path: str) -> None:
    """Entry of `python -m pipeline.dag.isolated JOB`: rebuild the task, run one attempt, write result."""
    from .workflow import import_stage_modules

    job = json.loads(Path(job_path).read_text())
    kind = import_stage_modules(tuple(job["modules"]))[job["kind"]]
    spec = TaskSpec(root=job["root"], stage=job["stage"], kind=kind,
                    config=build_config(kind.Config, job["config"], f"isolated {job['stage']}"),
                    sample=Sample(job["sample"]["id"], {k: tuple(v) for k, v in job["sample"]["inputs"].items()},
                                  job["sample"]["params"]),
                    key=job["key"], upstream=tuple(UpstreamRef(**r) for r in job["upstream"]),
                    seed=job["seed"], device=job["device"], retries=0, force=False)
    inputs, _ = _gather_inputs(Store(spec.root), spec)
    log = _open_log(spec, Path(job["log_file"]))
    outcome = _attempt_in_process(spec, inputs, Path(job["out_dir"]), job["attempt"], log)
    Path(job["result"]).write_text(json.dumps(outcome, allow_nan=False))


def _open_log(spec: TaskSpec, path: Path) -> logging.Logger:
    """A logger for one sample, writing to its log file (opened only if something is logged).

    Why a bare Logger: `logging.getLogger` keeps every named logger forever (a leak over 100k
    samples), and creating the file lazily keeps quiet samples cheap.
    """
    log = logging.Logger(f"nabc.{spec.stage}.{spec.sample.id}", logging.INFO)
    handler = logging.FileHandler(path, delay=True)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    return log


def _close_log(log: logging.Logger) -> None:
    for h in list(log.handlers):
        h.close()
        log.removeHandler(h)


def run_task(spec: TaskSpec, *_upstream_results: TaskResult) -> TaskResult:
    """Run one sample (the dask task). Upstream results only order tasks; the store is the truth."""
    store = Store(spec.root)
    done = store.load(spec.stage, spec.key)
    if done is not None and not spec.force and is_current(store, done, failed_inputs_stale=False):
        return TaskResult(spec.stage, spec.sample.id, spec.key, "cached")
    # an artifact found now is forced or stale: ours replaces it; one that appears while we run
    # comes from a duplicate of this task (same key, same output) and is kept
    replace = done is not None
    inputs, missing = _gather_inputs(store, spec)
    if missing and not spec.kind.allow_missing_inputs:
        names = ", ".join(f"{r.stage}/{r.sample_id}" for r in missing[:3]) + (" ..." if len(missing) > 3 else "")
        return TaskResult(spec.stage, spec.sample.id, spec.key, "skipped", reason=f"upstream unavailable: {names}")
    log_file = store.log_path(spec.stage, spec.key)
    log = _open_log(spec, log_file)
    started, outcome, attempts = time.time(), {}, []
    try:
        for attempt in range(spec.retries + 1):
            out_dir = store.new_temp_dir(spec.stage, spec.key)
            t0 = time.perf_counter()
            if spec.kind.isolate:
                outcome = _attempt_isolated(spec, out_dir, attempt, log_file)
            else:
                outcome = _attempt_in_process(spec, inputs, out_dir, attempt, log)
            seconds = time.perf_counter() - t0
            if outcome["status"] in ("ok", "rejected"):
                manifest = {
                    "stage": spec.stage, "kind": spec.kind.name, "code_version": spec.kind.code_version,
                    "key": spec.key, "sample_id": spec.sample.id, "params": spec.sample.params,
                    "config": config_to_data(spec.config), "seed": spec.seed, "device": spec.device,
                    "status": outcome["status"], "reason": outcome.get("reason", ""),
                    "metrics": outcome["metrics"], "attempts": attempt + 1,
                    "upstream": [dataclasses.asdict(r) for r in spec.upstream],
                    "missing_inputs": [dataclasses.asdict(r) for r in missing],
                    "versions": dependency_versions(spec.kind.dependencies),
                    "timings": {"started": started, "seconds": round(seconds, 6)},
                }
                store.commit(spec.stage, spec.key, out_dir, manifest, replace=replace)
                return TaskResult(spec.stage, spec.sample.id, spec.key, outcome["status"], seconds,
                                  outcome.get("reason", ""), outcome["metrics"])
            shutil.rmtree(out_dir, ignore_errors=True)
            attempts.append({"attempt": attempt, "reason": outcome["reason"], "seconds": round(seconds, 6)})
            log.error("attempt %d failed: %s\n%s", attempt, outcome["reason"], outcome.get("traceback", ""))
        store.record_failure(spec.stage, spec.key, {
            "stage": spec.stage, "sample_id": spec.sample.id, "key": spec.key, "reason": outcome["reason"],
            "traceback": outcome.get("traceback", ""), "attempts": attempts, "time": time.time()})
        return TaskResult(spec.stage, spec.sample.id, spec.key, "failed", time.time() - started, outcome["reason"])
    finally:
        _close_log(log)
