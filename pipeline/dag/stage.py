"""What a stage is: a name, a code version, a frozen config, declared inputs and a pure-ish run.

A stage subclasses `Stage` and registers itself with `@register`:

    @register
    class Square(Stage):
        name = "square"
        code_version = "1"
        Config = SquareConfig            # frozen, kw_only dataclass, one doc per field
        inputs = ("numbers",)            # upstream slots; a workflow may wire each to any stage

        def samples(self, cfg, upstream):        # upstream: slot -> upstream sample ids
            return [Sample(id=i, inputs={"numbers": (i,)}) for i in upstream["numbers"]]

        def run(self, cfg, inputs, ctx):         # inputs: slot -> list[Artifact]
            ...write files under ctx.out_dir...
            return {"metric": 1.0}               # JSON metrics for the manifest

`samples` depends on the config and the upstream sample ids only, never on upstream *outputs*, so a
whole run is planned (and its task counts listed) before anything executes.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np


@dataclasses.dataclass(frozen=True)
class Sample:
    """One unit of work of a stage.

    id: unique within the stage, used in keys, rng streams and reports.
    inputs: slot -> ids of the upstream samples this one reads.
    params: JSON data derived from the config at plan time (e.g. this body's phenotypes).
    """

    id: str
    inputs: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    params: dict[str, Any] = dataclasses.field(default_factory=dict)


#: keys of a workflow's [stages.X] table that belong to the engine, not to the stage's config
RESERVED_KEYS = ("kind", "inputs", "retries", "timeout_s", "min_usable")


class TimedOut(Exception):
    """The wall-clock safety net expired (`ctx.check_time()` raises it; a stage may raise it too).

    Why not a rejection: a sample's result must be a function of its key, and how long an attempt
    took depends on the machine's load. So the engine records a retryable failure, commits nothing
    and does not count the attempt as a quality retry: the next run tries the sample afresh.
    """


class Rejected(Exception):
    """Raised by `run` for a quality failure: files and metrics are kept, downstream excludes it.
    `final`: no retry can cure it (a broken start, not a setting), so a stage with
    `retry_rejected` commits it at once instead of paying for a retry that cannot pass."""

    def __init__(self, reason: str, metrics: dict[str, Any] | None = None, final: bool = False):
        super().__init__(reason)
        self.reason = reason
        self.metrics = metrics or {}
        self.final = bool(final)


@dataclasses.dataclass
class Context:
    """What a stage may use besides its config and inputs (stages never read globals or env).

    rng(stream) / shared_rng(stream): random generators, see their docs. out_dir: where outputs go (a temp dir, moved
    into the store on success). scratch: a temp dir, made on first use and deleted afterwards (on the
    store's filesystem, so a file can be `os.replace`d from it into out_dir). device: 'cuda' for a
    sample whose `resources` ask for a GPU in a CUDA run (its worker sees one GPU, pinned by
    CUDA_VISIBLE_DEVICES), else 'cpu'. resources: what the worker granted (threads, GPU, ...).
    attempt: 0 for the first try, 1.. for retries, so a stage can retry with safer parameters.
    deadline: `time.monotonic()` at which this attempt's wall-clock safety net (`timeout_s`)
    expires, or None. cache_dir: the workflow's folder of heavy builds ([run] cache_dir; empty:
    the project's default). A stage's budgets count frames or iterations, never seconds; a long loop
    calls `check_time()` now and then so the engine can stop it (isolated stages are also killed).
    """

    stage: str
    sample: Sample
    out_dir: Path
    log: logging.Logger
    device: str
    resources: dict[str, float]
    attempt: int
    seed: int = 0
    deadline: float | None = None
    cache_dir: str = ""
    _streams: dict = dataclasses.field(default_factory=dict, init=False, repr=False)

    def time_left(self) -> float | None:
        """Seconds until the safety net expires (None: no limit). For logging, never for results."""
        return None if self.deadline is None else self.deadline - time.monotonic()

    def check_time(self) -> None:
        """Raise `TimedOut` once the deadline has passed (cheap: call it once per frame)."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise TimedOut("wall-clock safety net expired")

    def rng(self, stream: str = "") -> np.random.Generator:
        """This sample's own generator of `stream`: a function of (root seed, stage, stream,
        sample id), so two samples never share draws and a sample's draws do not depend on which
        other samples exist or run first. Asking again for a stream continues it (one generator
        per stream and context), so independent draws of one sample take one stream each
        (e.g. ``ctx.rng("identity_sdf")``, ``ctx.rng("skinning")``)."""
        return self._stream(stream, self.sample.id)

    def shared_rng(self, stream: str) -> np.random.Generator:
        """A generator of `stream` shared by every sample of this stage that asks for it: the
        same draws in each (a function of root seed, stage and stream only).

        For draws that must agree across samples, named so at the call: a grid of K identities
        x M shapes needs identity k drawn the same way in each of its M samples
        (``shared_rng(f"identity/{k}")``), and a pose set is the same for every garment.
        """
        if not stream:
            raise ValueError("shared_rng needs a stream name (what the samples share)")
        return self._stream(stream, None)

    def _stream(self, stream: str, sample_id: str | None) -> np.random.Generator:
        from .keys import rng_for

        key = (stream, sample_id)
        if key not in self._streams:
            # The unnamed per-sample stream is rng_for(seed, stage, sample), the engine's original
            # per-sample generator, so results drawn from it keep their bytes.
            name = f"{self.stage}#{stream}" if stream else self.stage
            self._streams[key] = rng_for(self.seed, name, sample_id if sample_id is not None else "")
        return self._streams[key]

    @property
    def scratch(self) -> Path:
        path = self.out_dir.with_name(self.out_dir.name + ".scratch")
        path.mkdir(exist_ok=True)
        return path


class Stage:
    """Base class of stages; see the module docstring."""

    name: ClassVar[str]
    code_version: ClassVar[str]
    Config: ClassVar[type]
    inputs: ClassVar[tuple[str, ...]] = ()
    #: extra tries of a failing sample within a run (a retry sees ctx.attempt > 0 and runs with
    #: config_for_attempt(cfg, attempt))
    retries: ClassVar[int] = 0
    #: a rejected sample (a quality failure) also gets the extra tries; the last rejection is kept
    retry_rejected: ClassVar[bool] = False
    #: wall-clock safety net of one attempt, seconds (None: none); not part of the key. Its expiry
    #: is a retryable failure, never a result: budgets that shape results count frames/iterations
    timeout_s: ClassVar[float | None] = None
    #: run each sample in a fresh subprocess (Blender, simulators: leaks and crashes stay there)
    isolate: ClassVar[bool] = False
    #: an aggregating stage runs with the inputs that exist when some upstream samples failed
    allow_missing_inputs: ClassVar[bool] = False
    #: importable distributions whose versions go into each manifest
    dependencies: ClassVar[tuple[str, ...]] = ("numpy",)
    #: on a CUDA run each sample takes one GPU worker (the default `resources`)
    uses_gpu: ClassVar[bool] = False

    def samples(self, cfg: Any, upstream: dict[str, list[str]]) -> list[Sample]:
        raise NotImplementedError

    def resources(self, cfg: Any, device: str) -> dict[str, float]:
        """Dask worker resources a sample needs, e.g. {'GPU': 1} or {'blender': 1, 'MEMORY': 8}.
        The default: one GPU on a CUDA run if the stage `uses_gpu`, else none."""
        return {"GPU": 1} if self.uses_gpu and device.startswith("cuda") else {}

    def config_for_attempt(self, cfg: Any, attempt: int) -> Any:
        """The settings attempt `attempt` (0 first) runs with: a retry may take safer ones, as data
        (the manifest records them). Default: the same config every time."""
        return cfg

    def run(self, cfg: Any, inputs: dict[str, list[Artifact]], ctx: Context) -> dict[str, Any]:
        raise NotImplementedError

    def batch_size(self, cfg: Any) -> int:
        """Samples per task. Above 1 the engine hands a worker up to that many samples at once
        (fixed chunks of the plan, so a batch's members do not depend on machine load or on what
        finished first) and calls `run_batch`; every sample still gets its own artifact, manifest,
        metrics and failure record. Default 1: one sample per task, `run`."""
        return 1

    def run_batch(self, cfg: Any, inputs: list[dict[str, list[Artifact]]],
                  ctxs: list[Context]) -> list[dict[str, Any] | BaseException]:
        """Run several samples together (e.g. as the worlds of one simulation); per sample, in
        order, its metrics or the exception that ended it (`Rejected` keeps its files, anything
        else is a failure of that sample only). Default: `run` one after another."""
        out: list[dict[str, Any] | BaseException] = []
        for inp, ctx in zip(inputs, ctxs):
            try:
                out.append(self.run(cfg, inp, ctx) or {})
            except Exception as exc:  # one sample's failure, recorded as that sample's
                out.append(exc)
        return out


_REGISTRY: dict[str, type[Stage]] = {}


def register(cls: type[Stage]) -> type[Stage]:
    """Class decorator: make a stage kind available to workflow files by its `name`."""
    for attr in ("name", "code_version", "Config"):
        if not hasattr(cls, attr):
            raise TypeError(f"stage class {cls.__qualname__} lacks '{attr}'")
    params = getattr(cls.Config, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"{cls.__qualname__}.Config must be a frozen dataclass")
    clash = {f.name for f in dataclasses.fields(cls.Config)} & set(RESERVED_KEYS)
    if clash:
        raise TypeError(f"{cls.__qualname__}.Config uses reserved workflow key(s) {sorted(clash)}")
    other = _REGISTRY.get(cls.name)
    if other is not None and other.__qualname__ != cls.__qualname__:
        raise TypeError(f"two stage classes named '{cls.name}': {other.__qualname__}, {cls.__qualname__}")
    _REGISTRY[cls.name] = cls
    return cls


def registered() -> dict[str, type[Stage]]:
    """Stage kinds known in this process (`workflow.import_stage_modules` imports the installed ones)."""
    return dict(_REGISTRY)


from .store import Artifact
