"""Running one sample on a worker: inputs, retries, isolation, commit, failure records.

`run_task` never raises for a stage's own error: the error becomes a failure record and a result,
so one bad sample never stops a run. It is idempotent: a task that dask reschedules after a worker
died finds its committed artifact and returns at once.

The wall-clock safety net (`timeout_s`, per attempt, not in the key): an isolated attempt's
process group is killed when it expires; an in-process attempt sees `ctx.deadline` and stops when
it calls `ctx.check_time()`. Either way, and when a stage raises `TimedOut` itself, the sample gets
a failure record marked retryable and timed out, no artifact, and no further attempt in this run:
a retry would see `ctx.attempt > 0` and take the stage's safer (different) settings, so machine
load would choose the result. The next run tries it afresh from attempt 0.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from importlib import metadata
from pathlib import Path
from typing import Any

from .config import build_config, config_to_data
from .plan import UpstreamRef, is_current
from .stage import Context, Rejected, Sample, Stage, TimedOut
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
    timeout_s: float | None = None  # wall-clock safety net of one attempt (not in the key)
    cache_dir: str = ""  # [run] cache_dir (not in the key)


@dataclasses.dataclass(frozen=True)
class TaskResult:
    """What became of one sample in this run.

    timed_out: a failed result whose attempt hit the wall-clock safety net (retryable).
    cached_ok: for status cached, whether the stored artifact is ok (False: a rejected one).
    """

    stage: str
    sample_id: str
    key: str
    status: str  # ok | rejected | failed | skipped | cached
    seconds: float = 0.0
    reason: str = ""
    metrics: dict[str, Any] = dataclasses.field(default_factory=dict)
    timed_out: bool = False
    cached_ok: bool = True

    @property
    def usable(self) -> bool:
        """Whether downstream stages get this sample (ok now, or an ok artifact from before)."""
        return self.status == "ok" or (self.status == "cached" and self.cached_ok)


def timeout_reason(seconds: float, timeout_s: float | None) -> str:
    limit = f"timeout_s = {timeout_s:g}" if timeout_s is not None else "raised by the stage"
    return f"timed out after {seconds:.1f} s (wall-clock safety net, {limit}): retryable, rerun to retry"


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
                        attempt: int, log: logging.Logger, deadline: float | None = None) -> dict[str, Any]:
    """Run the stage once here; returns {'status': ok|rejected|timeout|error, ...}.
    deadline: `time.monotonic()` at which the safety net expires (the stage polls it)."""
    ctx = Context(stage=spec.stage, sample=spec.sample, out_dir=out_dir, log=log, device=spec.device,
                  resources=_granted_resources(), attempt=attempt, seed=spec.seed, deadline=deadline,
                  cache_dir=spec.cache_dir)
    try:
        stage = spec.kind()
        metrics = stage.run(stage.config_for_attempt(spec.config, attempt), inputs, ctx) or {}
        json.dumps(metrics, allow_nan=False)  # metrics must be JSON data: fail here, not at commit
        return {"status": "ok", "metrics": metrics}
    except Rejected as rej:
        return {"status": "rejected", "reason": rej.reason, "metrics": rej.metrics, "final": rej.final}
    except TimedOut as exc:
        return {"status": "timeout", "reason": str(exc), "traceback": traceback.format_exc()}
    except Exception as exc:  # a stage's bug or bad input: record it, the run goes on
        return {"status": "error", "reason": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    finally:
        scratch = out_dir.with_name(out_dir.name + ".scratch")
        if scratch.exists():
            shutil.rmtree(scratch, ignore_errors=True)


def _inheritable_path() -> list[str]:
    """This process's sys.path for a child, less what `import bpy` prepends (bpy/<version>/scripts/...):
    on a child's PYTHONPATH those folders come before site-packages and their inner `bpy` package
    shadows the real one (ModuleNotFoundError: _bpy); the child's own `import bpy` adds them again."""
    def blender_scripts(p: str) -> bool:
        parts = Path(p).parts
        return any(a == "bpy" and b == "scripts" for a, b in zip(parts, parts[2:]))

    return [p for p in sys.path if p and not blender_scripts(p)]


def _attempt_isolated(spec: TaskSpec, out_dir: Path, attempt: int, log_file: Path,
                      deadline: float | None = None) -> dict[str, Any]:
    """Run the stage once in a fresh Python process; a crash there is a failure here, not a dead worker."""
    return run_isolated({**task_job(spec, attempt), "sample": dataclasses.asdict(spec.sample), "key": spec.key,
                         "upstream": [dataclasses.asdict(r) for r in spec.upstream], "out_dir": str(out_dir),
                         "log_file": str(log_file)}, spec.stage, deadline)


def task_job(spec: TaskSpec, attempt: int) -> dict[str, Any]:
    """The job file's fields that every sample of a task shares (an isolated child rebuilds the task)."""
    return {"root": spec.root, "stage": spec.stage, "kind": spec.kind.name, "kind_module": spec.kind.__module__,
            "modules": list(spec.modules), "cache_dir": spec.cache_dir, "config": config_to_data(spec.config),
            "seed": spec.seed, "device": spec.device, "attempt": attempt}


def run_isolated(job: dict[str, Any], stage: str, deadline: float | None) -> dict[str, Any]:
    """`python -m pipeline.dag.isolated JOB` with `job`; returns the JSON the child wrote, or a
    timeout / error outcome if it was killed at `deadline` or died.

    The child leads a process group of its own, so that when `deadline` passes the whole group is
    killed (a simulator's helper processes too), and it kills that group itself if this worker
    dies (see `_die_with_parent`).
    """
    with tempfile.TemporaryDirectory(prefix=f"nabc-iso-{stage}-") as tmp:
        job_file, result = Path(tmp) / "job.json", Path(tmp) / "result.json"
        job_file.write_text(json.dumps({**job, "result": str(result), "parent": os.getpid(),
                                        "time_left": None if deadline is None else deadline - time.monotonic()}))
        # the child sees the modules this worker sees (plugins included), whatever launched the worker
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(_inheritable_path()))
        proc = subprocess.Popen([sys.executable, "-m", "pipeline.dag.isolated", str(job_file)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                                start_new_session=True)
        try:
            _, stderr = proc.communicate(timeout=None if deadline is None else max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            return {"status": "timeout", "reason": "killed at the deadline"}
        except BaseException:  # this worker is being stopped: take the child's group with it
            _kill_group(proc)
            raise
        if result.is_file():
            return json.loads(result.read_text())
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
        return {"status": "error", "reason": f"isolated process died ({how})", "traceback": stderr[-4000:]}


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the child's process group and reap the child."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:  # a grandchild left the group and holds the pipes: stop reading
        proc.wait()


def _die_with_parent(parent: int) -> None:
    """In an isolated child: kill this process group once the worker that started it is gone.

    Why: the child has a session of its own (so a timeout can kill its group), hence no signal sent
    to the run's group reaches it; without this, killing a run would leave its simulators running.
    """
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os.killpg(os.getpgrp(), signal.SIGKILL)

    threading.Thread(target=watch, daemon=True, name="nabc-parent-watch").start()


def isolated_main(job_path: str) -> None:
    """Entry of `python -m pipeline.dag.isolated JOB` for one sample: rebuild the task, run one
    attempt, write the result (a batch's job goes to pipeline.dag.batch.isolated_batch_main)."""
    job = json.loads(Path(job_path).read_text())
    _die_with_parent(job["parent"])
    deadline = None if job["time_left"] is None else time.monotonic() + job["time_left"]
    spec = spec_from_job(job, job)
    inputs, _ = _gather_inputs(Store(spec.root), spec)
    log = _open_log(spec, Path(job["log_file"]))
    outcome = _attempt_in_process(spec, inputs, Path(job["out_dir"]), job["attempt"], log, deadline)
    Path(job["result"]).write_text(json.dumps(outcome, allow_nan=False))


def spec_from_job(job: dict[str, Any], member: dict[str, Any]) -> TaskSpec:
    """The TaskSpec of one sample (`member`: its sample, key and upstream) of an isolated job."""
    import importlib

    from .stage import registered
    from .workflow import import_stage_modules

    # only the stage's own module: every product stage would import torch and more (seconds per sample)
    try:
        importlib.import_module(job["kind_module"])
    except ImportError:
        pass
    kind = registered().get(job["kind"]) or import_stage_modules(tuple(job["modules"]))[job["kind"]]
    sample = member["sample"]
    return TaskSpec(root=job["root"], stage=job["stage"], kind=kind,
                    config=build_config(kind.Config, job["config"], f"isolated {job['stage']}"),
                    sample=Sample(sample["id"], {k: tuple(v) for k, v in sample["inputs"].items()}, sample["params"]),
                    key=member["key"], upstream=tuple(UpstreamRef(**r) for r in member["upstream"]),
                    seed=job["seed"], device=job["device"], retries=0, force=False, cache_dir=job["cache_dir"])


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


def prepare(store: Store, spec: TaskSpec) -> TaskResult | tuple[dict[str, list[Artifact]], list[UpstreamRef], bool]:
    """A sample's result without running it (cached: complete and current; skipped: inputs
    missing), else (inputs, missing inputs, whether a stale or forced artifact gets replaced)."""
    done = store.load(spec.stage, spec.key)
    if done is not None and not spec.force and is_current(store, done, failed_inputs_stale=False):
        return TaskResult(spec.stage, spec.sample.id, spec.key, "cached", reason=done.manifest.get("reason", ""),
                          cached_ok=done.ok)
    inputs, missing = _gather_inputs(store, spec)
    if missing and not spec.kind.allow_missing_inputs:
        names = ", ".join(f"{r.stage}/{r.sample_id}" for r in missing[:3]) + (" ..." if len(missing) > 3 else "")
        return TaskResult(spec.stage, spec.sample.id, spec.key, "skipped", reason=f"upstream unavailable: {names}")
    # an artifact found now is forced or stale: ours replaces it; one that appears while we run
    # comes from a duplicate of this task (same key, same output) and is kept
    return inputs, missing, done is not None


def run_task(spec: TaskSpec, *_upstream_results: TaskResult) -> TaskResult:
    """Run one sample (the dask task). Upstream results only order tasks; the store is the truth."""
    store = Store(spec.root)
    ready = prepare(store, spec)
    if isinstance(ready, TaskResult):
        return ready
    inputs, missing, replace = ready
    log_file = store.log_path(spec.stage, spec.key)
    log = _open_log(spec, log_file)
    try:
        return _attempts(spec, store, inputs, missing, replace, log, log_file)
    finally:
        _close_log(log)


def _attempts(spec: TaskSpec, store: Store, inputs: dict[str, list[Artifact]], missing: list[UpstreamRef],
              replace: bool, log: logging.Logger, log_file: Path) -> TaskResult:
    """Try the sample up to 1 + retries times; commit the first ok/rejected outcome (a rejection is
    tried again while tries remain if the stage has `retry_rejected`), else record a failure. A
    timed-out attempt ends the tries (see the module docstring)."""
    tries = Tries(spec, missing, replace, log)
    for attempt in range(spec.retries + 1):
        out_dir = store.new_temp_dir(spec.stage, spec.key)
        t0 = time.perf_counter()
        deadline = None if spec.timeout_s is None else time.monotonic() + spec.timeout_s
        if spec.kind.isolate:
            outcome = _attempt_isolated(spec, out_dir, attempt, log_file, deadline)
        else:
            outcome = _attempt_in_process(spec, inputs, out_dir, attempt, log, deadline)
        result = tries.conclude(store, outcome, attempt, out_dir, time.perf_counter() - t0)
        if result is not None:
            return result
    raise AssertionError("unreachable: the last attempt always concludes")


@dataclasses.dataclass
class Tries:
    """One sample's attempts so far (a batch keeps one per member): what `conclude` needs to commit
    an outcome or record the failure."""

    spec: TaskSpec
    missing: list[UpstreamRef]
    replace: bool
    log: logging.Logger
    started: float = dataclasses.field(default_factory=time.time)
    earlier: list[dict] = dataclasses.field(default_factory=list)

    def conclude(self, store: Store, outcome: dict[str, Any], attempt: int, out_dir: Path,
                 seconds: float) -> TaskResult | None:
        """Commit an ok (or final rejected) outcome, or record the failure after the last try;
        None: try again (a failed attempt, or a rejection the stage retries)."""
        spec = self.spec
        retry_rejection = (outcome["status"] == "rejected" and spec.kind.retry_rejected
                           and not outcome.get("final") and attempt < spec.retries)
        if outcome["status"] in ("ok", "rejected") and not retry_rejection:
            manifest = _manifest(spec, outcome, attempt, self.earlier, self.missing, self.started, seconds)
            store.commit(spec.stage, spec.key, out_dir, manifest, replace=self.replace)
            return TaskResult(spec.stage, spec.sample.id, spec.key, outcome["status"], seconds,
                              outcome.get("reason", ""), outcome["metrics"])
        # nothing of a failed or killed attempt is kept (an isolated child could not tidy up)
        shutil.rmtree(out_dir, ignore_errors=True)
        shutil.rmtree(out_dir.with_name(out_dir.name + ".scratch"), ignore_errors=True)
        if outcome["status"] == "timeout":
            outcome = dict(outcome, reason=timeout_reason(seconds, spec.timeout_s))
        self.earlier.append({"attempt": attempt, "status": outcome["status"], "reason": outcome["reason"],
                             "seconds": round(seconds, 6)})
        self.log.error("attempt %d %s: %s\n%s", attempt, "rejected" if retry_rejection else "failed",
                       outcome["reason"], outcome.get("traceback", ""))
        timed_out = outcome["status"] == "timeout"
        if not timed_out and attempt < spec.retries:
            return None
        store.record_failure(spec.stage, spec.key, {
            "stage": spec.stage, "sample_id": spec.sample.id, "key": spec.key, "reason": outcome["reason"],
            "traceback": outcome.get("traceback", ""), "attempts": self.earlier, "time": time.time(),
            # retryable: the failure says nothing about the sample (the machine was slow); a rerun should pass
            "timed_out": timed_out, "retryable": timed_out})
        return TaskResult(spec.stage, spec.sample.id, spec.key, "failed", time.time() - self.started,
                          outcome["reason"], timed_out=timed_out)


def _manifest(spec: TaskSpec, outcome: dict[str, Any], attempt: int, earlier: list[dict], missing: list[UpstreamRef],
              started: float, seconds: float) -> dict[str, Any]:
    """The manifest of a committed sample (the store adds the file list and checksums): `attempt`
    is the committed one (0 first), `earlier` the failed or rejected tries before it."""
    attempt_config = spec.kind().config_for_attempt(spec.config, attempt)
    return {
        "stage": spec.stage, "kind": spec.kind.name, "code_version": spec.kind.code_version,
        "key": spec.key, "sample_id": spec.sample.id, "params": spec.sample.params,
        "config": config_to_data(spec.config), "seed": spec.seed, "device": spec.device,
        "status": outcome["status"], "reason": outcome.get("reason", ""),
        "metrics": outcome["metrics"], "attempts": attempt + 1, "earlier_attempts": earlier,
        # the settings the committed attempt ran with, where a retry changed them (the key is the config's)
        **({"attempt_config": config_to_data(attempt_config)} if attempt_config != spec.config else {}),
        "upstream": [dataclasses.asdict(r) for r in spec.upstream],
        "missing_inputs": [dataclasses.asdict(r) for r in missing],
        "versions": dependency_versions(spec.kind.dependencies),
        "timings": {"started": started, "seconds": round(seconds, 6)},
    }
