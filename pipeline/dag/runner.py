"""Executing a plan on dask.distributed: a LocalCluster by default, or an existing scheduler.

Complete work is found from the store before any cluster starts, so resuming a finished run costs
only the planning. Tasks carry their stages' resource annotations (GPU, blender, MEMORY in GiB), and
a run that needs a resource no worker offers stops at once with the worker flag to add. With
`[run] device = "cuda"` the LocalCluster has one worker per GPU, pinned to it (see `cluster`); a
task whose stage asks for a GPU runs with device "cuda", every other task with "cpu".
"""
from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .batch import run_batch_task
from .cluster import ClusterError, gpu_device_ids, local_cluster
from .execute import TaskResult, TaskSpec, run_task
from .plan import PlannedSample, is_complete, make_plan
from .report import build_report, write_report
from .store import Store
from .workflow import Workflow

STATUSES = ("cached", "ok", "rejected", "failed", "skipped")


class RunError(RuntimeError):
    """The run could not start or was misconfigured (not a sample failure: those are data)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunOptions:
    scheduler: str | None = None  # address of an existing dask scheduler; None: start a LocalCluster
    #: TLS to the scheduler (`cluster.tls_security`): CA, this client's certificate and key (PEM files)
    tls_ca_file: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    #: where the LocalCluster's dashboard listens: loopback unless asked otherwise ("" for none)
    dashboard_address: str = "127.0.0.1:0"
    workers: int | None = None  # LocalCluster CPU worker processes (default: CPU count; 0: GPU workers only)
    gpus: int | None = None  # LocalCluster GPU workers, one per GPU (device cuda only; default: every visible GPU)
    threads_per_worker: int = 1
    tasks_per_gpu: int = 1  # GPU tasks that share one GPU worker's GPU at once
    only: tuple[str, ...] = ()  # run these stages and what they need, nothing downstream
    force: tuple[str, ...] = ()  # recompute these stages even where complete
    progress: bool = True
    dry_run: bool = False
    #: called in the client after each finished sample with (result, finished so far, total): a
    #: caller's own progress report (the Blender add-on reads `nabc blender dress`'s lines)
    on_result: Callable[[TaskResult, int, int], None] | None = None


@contextlib.contextmanager
def run_lock(root: Path) -> Iterator[None]:
    """One run per store at a time (temp folders of a live run must not be cleared by another)."""
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".run.lock", "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunError(f"another nabc run is using {root}; wait for it or use another [run] root") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def resolve_device(device: str) -> str:
    if device != "auto":
        return device
    import torch  # only when asked to probe

    return "cuda" if torch.cuda.is_available() else "cpu"


def _check_names(wf: Workflow, names: tuple[str, ...], flag: str) -> None:
    unknown = [n for n in names if n not in wf.stages]
    if unknown:
        raise RunError(f"{flag} {', '.join(unknown)}: no such stage in {wf.path}; stages: {', '.join(wf.order)}")


@contextlib.contextmanager
def dask_client(opts: RunOptions, device: str) -> Iterator[Any]:
    """A Client of `opts.scheduler`, or of a LocalCluster made for `device` (closed on exit).

    The LocalCluster has `opts.workers` CPU workers (default: the CPU count) and, for a CUDA run,
    `opts.gpus` GPU workers (default: one per GPU torch sees), each pinned to its own GPU.
    """
    from distributed import Client

    if opts.scheduler:
        if opts.gpus is not None:
            raise RunError(f"--gpus {opts.gpus} shapes the LocalCluster only; on the cluster at {opts.scheduler} "
                           "start one worker per GPU: CUDA_VISIBLE_DEVICES=k dask worker ADDR --resources \"GPU=1\"")
        from .cluster import tls_security

        try:
            security = tls_security(opts.scheduler, opts.tls_ca_file, opts.tls_cert, opts.tls_key)
        except ClusterError as exc:
            raise RunError(str(exc)) from None
        client = Client(opts.scheduler, timeout="20s", **({"security": security} if security else {}))
        try:
            yield client
        finally:
            client.close()
        return
    cpu_workers = opts.workers if opts.workers is not None else (os.cpu_count() or 1)
    try:
        gpu_ids = gpu_device_ids(opts.gpus) if device.startswith("cuda") else []
        cluster = local_cluster(cpu_workers, gpu_ids, opts.threads_per_worker, opts.tasks_per_gpu,
                                dashboard_address=opts.dashboard_address)
    except ClusterError as exc:
        raise RunError(str(exc)) from None
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _check_resources(client: Any, needs: dict[str, dict[str, float]]) -> None:
    offered: dict[str, float] = {}
    for w in client.scheduler_info(n_workers=-1)["workers"].values():
        for k, v in (w.get("resources") or {}).items():
            offered[k] = max(offered.get(k, 0.0), float(v))
    for stage, res in needs.items():
        for k, v in res.items():
            if offered.get(k, 0.0) < v:
                raise RunError(f"stage {stage} needs worker resource {k}={v:g}, which no worker offers; "
                               f"start workers with `dask worker SCHEDULER --resources \"{k}={v:g}\"`")


def _task_units(wf: Workflow, plan, todo: list[PlannedSample], store: Store, device: str, opts: RunOptions):
    """The run's dask tasks: one sample each, or for a batched stage (batch_size > 1) the samples
    still to do of each fixed chunk of its plan; with the resources each stage needs."""
    from .batch import plan_batches

    specs: dict[tuple[str, str], TaskSpec] = {}
    needs: dict[str, dict[str, float]] = {}
    for p in todo:
        st = wf.stages[p.stage]
        res = st.kind().resources(st.config, device)
        if res:
            needs[p.stage] = res
        specs[(p.stage, p.key)] = TaskSpec(
            root=str(store.root), stage=p.stage, kind=st.kind, config=st.config, sample=p.sample, key=p.key,
            upstream=p.upstream, seed=wf.run.seed, device=device if res.get("GPU") else "cpu", retries=st.retries,
            force=p.stage in opts.force, modules=wf.run.modules, timeout_s=st.timeout_s,
            cache_dir=str(Path(wf.run.cache_dir).resolve()) if wf.run.cache_dir else "")
    units: list[tuple[list[PlannedSample], list[TaskSpec], dict[str, float]]] = []
    for stage in dict.fromkeys(p.stage for p in todo):
        st = wf.stages[stage]
        size = st.kind().batch_size(st.config)
        chunks = plan_batches(plan.samples[stage], size) if size > 1 else [[p] for p in plan.samples[stage]]
        for chunk in chunks:
            members = [p for p in chunk if (p.stage, p.key) in specs]
            if members:
                units.append((members, [specs[(p.stage, p.key)] for p in members], needs.get(stage, {})))
    return units, needs


def _submit_and_wait(client: Any, units: list[tuple[list[PlannedSample], list[TaskSpec], dict[str, float]]],
                     store: Store, progress: bool, on_result=None) -> list[TaskResult]:
    from dask.highlevelgraph import HighLevelGraph, MaterializedLayer
    from distributed import as_completed
    from tqdm import tqdm

    # One graph for the whole run (one scheduler update, not one per task), one layer per stage
    # carrying that stage's resource annotation. Raw task tuples keep dask from walking each spec.
    layers: dict[str, dict[str, Any]] = {}
    layer_res: dict[str, dict[str, float]] = {}
    layer_deps: dict[str, set[str]] = {}
    dask_key: dict[tuple[str, str], str] = {}
    origin: dict[str, list[PlannedSample]] = {}
    for members, member_specs, res in units:
        stage = members[0].stage
        k = f"nabc-{stage}-{members[0].key}" + (f"-batch{len(members)}" if len(members) > 1 else "")
        ups = [r for p in members for r in p.upstream]
        deps = sorted({dask_key[(r.stage, r.sample_id)] for r in ups if (r.stage, r.sample_id) in dask_key})
        batched = len(members) > 1 or wf_batched(member_specs[0])
        layers.setdefault(stage, {})[k] = ((run_batch_task, tuple(member_specs), *deps) if batched
                                           else (run_task, member_specs[0], *deps))
        layer_res[stage] = res
        layer_deps.setdefault(stage, set()).update(r.stage for r in ups if r.stage in layers and r.stage != stage)
        for p in members:
            dask_key[(p.stage, p.sample.id)] = k
        origin[k] = members
    graph = HighLevelGraph(
        {s: MaterializedLayer(t, annotations={"resources": layer_res[s]} if layer_res[s] else None)
         for s, t in layers.items()},
        layer_deps)
    futures = list(client.get(graph, list(origin), sync=False))
    per_stage: dict[str, int] = {}
    for members, _, _ in units:
        per_stage[members[0].stage] = per_stage.get(members[0].stage, 0) + len(members)
    total = sum(per_stage.values())
    bars = {s: tqdm(total=n, desc=f"{s:>12}", position=i, leave=True, disable=not progress or None,
                    dynamic_ncols=True) for i, (s, n) in enumerate(per_stage.items())}
    results = []
    # as_completed tracks the futures on the *current* client's loop unless told: with another
    # client current in this process (a notebook's, a test's), that is a foreign loop, whose
    # wake-ups from this client's thread can be lost, and the run waited forever (seen in CI)
    stream = as_completed(futures, loop=client.loop, with_results=True, raise_errors=False)
    for fut, res in _completed(stream):
        members = origin[fut.key]
        if isinstance(res, BaseException):  # the task never got to record it (a killed worker, a lost dependency)
            reason = f"{type(res).__name__}: {res}"
            for p in members:
                store.record_failure(p.stage, p.key, {"stage": p.stage, "sample_id": p.sample.id, "key": p.key,
                                                      "reason": reason, "traceback": "", "attempts": [],
                                                      "time": time.time()})
            res = [TaskResult(p.stage, p.sample.id, p.key, "failed", reason=reason) for p in members]
        for r in res if isinstance(res, list) else [res]:
            results.append(r)
            if on_result is not None:
                on_result(r, len(results), total)
            bars[r.stage].update(1)
            bars[r.stage].set_postfix_str(f"{r.status} {r.sample_id}"[:40], refresh=False)
    for b in bars.values():
        b.close()
    return results


def wf_batched(spec: TaskSpec) -> bool:
    """Whether the spec's stage runs in batches (a chunk with one sample to do is still a batch:
    its stage's `run_batch` runs it)."""
    return spec.kind().batch_size(spec.config) > 1


def _completed(stream: Any) -> Iterator[tuple[Any, Any]]:
    """(future, result or exception) pairs; errors come as their exception object."""
    for fut, res in stream:
        if fut.status == "error" and not isinstance(res, BaseException):
            res = fut.exception()
        yield fut, res


def run_workflow(wf: Workflow, opts: RunOptions = RunOptions(), client: Any = None) -> dict[str, Any]:
    """Run (or resume) `wf`; returns the run report (also written under `<root>/_runs/`).

    Sample failures do not raise: they are in the report. `report["errors"]` lists what makes the
    run a failed one (a stage that ran with nothing usable, timed-out samples; see
    `report.run_errors`) and `report["ok"]` is False then; `nabc data run` exits non-zero on it.

    `client`: an already connected dask Client to use (benchmarks, notebooks); else one is made
    from `opts` (a LocalCluster, or `opts.scheduler`).
    """
    _check_names(wf, opts.only, "--only")
    _check_names(wf, opts.force, "--force")
    t0 = time.perf_counter()
    stages = wf.upstream_closure(list(opts.only)) if opts.only else list(wf.order)
    plan = make_plan(wf, stages)
    store = Store(wf.root)
    device = resolve_device(wf.run.device)
    if opts.gpus and not device.startswith("cuda") and client is None and not opts.scheduler:
        raise RunError(f"--gpus {opts.gpus} needs [run] device = \"cuda\" (or \"auto\" on a machine with CUDA) "
                       f"in {wf.path}: on device {device!r} no stage asks for a GPU")
    cached, todo = [], []
    for stage, planned in plan.samples.items():
        forced = stage in opts.force
        for p in planned:
            art = None if forced else is_complete(store, p)
            if art is not None:  # a rejected artifact is cached too, and stays unusable downstream
                cached.append(TaskResult(stage, p.sample.id, p.key, "cached", reason=art.manifest.get("reason", ""),
                                         cached_ok=art.ok))
            else:
                todo.append(p)
    if opts.dry_run:
        return build_report(wf, plan, cached, [], time.perf_counter() - t0, dry_run=True, todo=todo)
    results: list[TaskResult] = []
    with run_lock(store.root):
        for stage in stages:
            store.clear_temp(stage)
        if todo:
            units, needs = _task_units(wf, plan, todo, store, device, opts)
            with contextlib.nullcontext(client) if client is not None else dask_client(opts, device) as c:
                _check_resources(c, needs)
                results = _submit_and_wait(c, units, store, opts.progress, opts.on_result)
        report = build_report(wf, plan, cached, results, time.perf_counter() - t0)
        write_report(store.root, report)
    return report
