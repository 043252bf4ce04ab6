"""Test-only stages (numbers -> square -> total) that exercise the engine with real files.

`trace` appends one line per execution to a file, so tests can count what was (re)done; `sleep_s`
stretches a task so a test can kill a run mid-way; `fail_ids` makes chosen samples raise;
`slow_ids` make chosen samples hang (while `slow_flag` exists), as a drape does on a busy machine,
to test the wall-clock safety net.
"""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time

import numpy as np

from core.config import doc_field
from pipeline.dag.stage import Rejected, Sample, Stage, register


def _trace(path: str, stage: str, sample_id: str) -> None:
    if path:
        with open(path, "a") as fh:  # O_APPEND: one short line per write stays whole across processes
            fh.write(f"{stage} {sample_id} {os.getpid()}\n")


@dataclasses.dataclass(frozen=True, kw_only=True)
class NumbersConfig:
    count: int = doc_field("how many samples")
    start: int = doc_field("first value", 0)
    sleep_s: float = doc_field("seconds each sample sleeps", 0.0)
    trace: str = doc_field("file that gets one line per execution", "")


@register
class Numbers(Stage):
    name = "numbers"
    code_version = "1"
    Config = NumbersConfig

    def samples(self, cfg, upstream):
        return [Sample(id=f"n{i:03d}", params={"value": cfg.start + i}) for i in range(cfg.count)]

    def run(self, cfg, inputs, ctx):
        _trace(cfg.trace, ctx.stage, ctx.sample.id)
        time.sleep(cfg.sleep_s)
        np.save(ctx.out_dir / "noise.npy", ctx.rng().standard_normal(8).astype(np.float32))
        (ctx.out_dir / "value.json").write_text(json.dumps({"value": ctx.sample.params["value"]}))
        return {"value": ctx.sample.params["value"]}


@dataclasses.dataclass(frozen=True, kw_only=True)
class SquareConfig:
    offset: float = doc_field("added to each square", 0.0)
    fail_ids: tuple[str, ...] = doc_field("sample ids that raise", ())
    fail_flag: str = doc_field("if set, fail_ids raise only while this file exists (a transient fault)", "")
    reject_ids: tuple[str, ...] = doc_field("sample ids that fail a quality gate", ())
    final_reject_ids: tuple[str, ...] = doc_field("sample ids rejected for good (Rejected(final=True): no retry)", ())
    crash_ids: tuple[str, ...] = doc_field("sample ids whose process dies (isolated stages only)", ())
    sleep_s: float = doc_field("seconds each sample sleeps", 0.0)
    trace: str = doc_field("file that gets one line per execution", "")
    slow_ids: tuple[str, ...] = doc_field("sample ids that hang for slow_s seconds", ())
    slow_flag: str = doc_field("if set, slow_ids hang only while this file exists (a busy machine)", "")
    slow_s: float = doc_field("how long a slow sample hangs", 60.0)
    poll: bool = doc_field("a hanging sample calls ctx.check_time() (else only a kill stops it)", True)
    helper_pid_file: str = doc_field("a hanging sample first starts a helper process and writes its pid here", "")


def _hang(cfg: SquareConfig, ctx) -> None:
    """Hang like a simulator that is not getting CPU: no result depends on how long this takes."""
    if cfg.helper_pid_file:  # a grandchild of the worker, which a timeout must kill too
        helper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
        with open(cfg.helper_pid_file, "w") as fh:
            fh.write(str(helper.pid))
    end = time.monotonic() + cfg.slow_s
    while time.monotonic() < end:
        if cfg.poll:
            ctx.check_time()
        time.sleep(0.02)


@register
class Square(Stage):
    name = "square"
    code_version = "1"
    Config = SquareConfig
    inputs = ("numbers",)

    def samples(self, cfg, upstream):
        return [Sample(id=i, inputs={"numbers": (i,)}) for i in upstream["numbers"]]

    def run(self, cfg, inputs, ctx):
        _trace(cfg.trace, ctx.stage, ctx.sample.id)
        time.sleep(cfg.sleep_s)
        if ctx.sample.id in cfg.crash_ids:
            os._exit(3)
        if ctx.sample.id in cfg.slow_ids and (not cfg.slow_flag or os.path.exists(cfg.slow_flag)):
            _hang(cfg, ctx)
        if ctx.sample.id in cfg.fail_ids and (not cfg.fail_flag or os.path.exists(cfg.fail_flag)):
            raise ValueError(f"sample {ctx.sample.id} is configured to fail")
        value = json.loads(inputs["numbers"][0].file("value.json").read_text())["value"]
        result = value * value + cfg.offset
        # a retry is a different computation (as a drape's safer settings are): the file says which ran
        (ctx.out_dir / "square.json").write_text(json.dumps({"square": result, "attempt": ctx.attempt}))
        if ctx.sample.id in cfg.final_reject_ids:
            raise Rejected("square broken from the start", {"square": result}, final=True)
        if ctx.sample.id in cfg.reject_ids:
            raise Rejected("square too large", {"square": result})
        return {"square": result}


@register
class IsolatedSquare(Square):
    name = "isolated_square"
    isolate = True


@register
class RetriedSquare(Square):
    """A rejection is retried with other settings, declared as data: the retry drops the
    rejecting ids unless `offset` is 13 (then the retry is rejected too) and adds 100."""

    name = "retried_square"
    retries = 1
    retry_rejected = True

    def config_for_attempt(self, cfg, attempt):
        if attempt == 0:
            return cfg
        return dataclasses.replace(cfg, offset=cfg.offset + 100,
                                   reject_ids=cfg.reject_ids if cfg.offset == 13 else ())


@dataclasses.dataclass(frozen=True, kw_only=True)
class TotalConfig:
    trace: str = doc_field("file that gets one line per execution", "")


@register
class Total(Stage):
    name = "total"
    code_version = "1"
    Config = TotalConfig
    inputs = ("square",)
    allow_missing_inputs = True

    def samples(self, cfg, upstream):
        return [Sample(id="all", inputs={"square": tuple(upstream["square"])})]

    def run(self, cfg, inputs, ctx):
        _trace(cfg.trace, ctx.stage, ctx.sample.id)
        total = sum(json.loads(a.file("square.json").read_text())["square"] for a in inputs["square"])
        (ctx.out_dir / "total.json").write_text(json.dumps({"total": total, "n": len(inputs["square"])}))
        return {"total": total, "n": len(inputs["square"])}


@register
class BlenderSquare(Square):
    """A Square that asks for the 'blender' worker resource (routing test)."""

    name = "blender_square"

    def resources(self, cfg, device):
        return {"blender": 1}


@register
class GpuSquare(Square):
    name = "gpu_square"

    def resources(self, cfg, device):
        return {"GPU": 1}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProbeConfig:
    sleep_s: float = doc_field("seconds each sample sleeps (so that every worker gets some)", 0.0)


def _probe(cfg: ProbeConfig, ctx) -> dict:
    """Where this sample ran: process, the GPU its worker is pinned to, the device it was given.
    (A stage never reads the environment; this one exists to test the pinning.)"""
    time.sleep(cfg.sleep_s)
    return {"pid": os.getpid(), "visible": os.environ.get("CUDA_VISIBLE_DEVICES"), "device": ctx.device,
            "gpu": ctx.resources.get("GPU", 0.0)}


@register
class GpuProbe(Stage):
    """Asks for a GPU and records where it ran (multi-GPU routing test)."""

    name = "gpu_probe"
    code_version = "1"
    Config = ProbeConfig
    inputs = ("numbers",)

    def samples(self, cfg, upstream):
        return [Sample(id=i, inputs={"numbers": (i,)}) for i in upstream["numbers"]]

    def resources(self, cfg, device):
        return {"GPU": 1}

    def run(self, cfg, inputs, ctx):
        return _probe(cfg, ctx)


@register
class IsolatedGpuProbe(GpuProbe):
    name = "isolated_gpu_probe"
    isolate = True


@register
class BlenderProbe(GpuProbe):
    """Asks for the 'blender' resource (CPU workers only) and records where it ran."""

    name = "blender_probe"

    def resources(self, cfg, device):
        return {"blender": 1}


@register
class PatientSquare(Square):
    """A Square whose kind sets a default wall-clock safety net (a workflow may override it)."""

    name = "patient_square"
    timeout_s = 120.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class BatchedSquareConfig(SquareConfig):
    batch: int = doc_field("samples per task (the engine's batch size)", 3)
    batch_trace: str = doc_field("file that gets one line per batch call: the member ids", "")
    explode_ids: tuple[str, ...] = doc_field("members whose world 'explodes' (their own failure)", ())
    poison_ids: tuple[str, ...] = doc_field("members whose input makes the whole batch call raise", ())


@register
class BatchedSquare(Square):
    """Square in batches, as a batched simulator steps several worlds at once: one `run_batch`
    call per batch (traced), every member its own result; `explode_ids` fail alone."""

    name = "batched_square"
    Config = BatchedSquareConfig

    def batch_size(self, cfg):
        return cfg.batch

    def run_batch(self, cfg, inputs, ctxs):
        if cfg.batch_trace:
            with open(cfg.batch_trace, "a") as fh:
                fh.write(f"{ctxs[0].attempt} " + ",".join(c.sample.id for c in ctxs) + "\n")
        time.sleep(cfg.sleep_s)
        poison = [c.sample.id for c in ctxs if c.sample.id in cfg.poison_ids]
        if poison:  # as a simulator whose model will not build from one member's input
            raise ValueError(f"the batch's model cannot be built: {poison[0]}'s start is degenerate")
        out = []
        for inp, ctx in zip(inputs, ctxs):
            if ctx.sample.id in cfg.explode_ids and ctx.attempt == 0:
                out.append(FloatingPointError(f"world {ctx.sample.id} exploded (NaN velocities)"))
                continue
            try:
                out.append(Square.run(self, dataclasses.replace(cfg, sleep_s=0.0), inp, ctx))
            except Exception as exc:  # that member's own failure
                out.append(exc)
        return out


@register
class IsolatedBatchedSquare(BatchedSquare):
    name = "isolated_batched_square"
    isolate = True
