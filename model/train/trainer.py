"""The staged auto-decoder training loop: identity, clothing, shape, skinning, pose.

    result = train(TrainConfig(...), data, "runs/model", device="cuda")

Each stage optimises its own network (and, for identity and clothing, the latent codes of the
training objects) with Adam, warm-up + cosine decay, gradient clipping; CUDA runs use bf16
autocast and TF32, and draw each stage's batches on the GPU from its records held there
(``model.train.resident``; a stage too large for ``TrainConfig.resident_max_gib`` streams from
the host, as the CPU does). Progress: a tqdm bar per stage; the loss history goes to the checkpoints and
to ``curves.png``. Re-running on the same out_dir resumes from the latest checkpoint (the stage
and step it reached, optimiser moments included).

Under torchrun (one process per GPU, see ``model.train.distributed``) every rank draws its own
samples, gradients are averaged over the ranks each step, and rank 0 alone writes checkpoints,
the model, history and curves and shows the bars; the effective batch is world x batch_objects.
"""
from __future__ import annotations

import inspect
import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import torch

from core.config import build_config, config_to_data
from core.files import write_json_atomic
from model.nets.model import FourSpaceModel
from model.train import checkpoint as ckpt
from model.train import distributed as ddp
from model.train.config import StageConfig, TrainConfig
from model.train.data import POINT_GROUPS, TrainingData, check_sample, collate
from model.train.losses import stage_loss
from model.train.prefetch import Prefetched
from model.train.resident import ResidentRecords


@dataclass
class TrainResult:
    """What ``train`` did: the model, its folder and per-stage summaries."""

    model: FourSpaceModel
    out_dir: Path
    stages: dict[str, dict[str, Any]]
    history: dict[str, list[list[float]]]
    rank: int = 0  # this process's rank (0 in a single process); only rank 0 wrote files


def stage_parameters(model: FourSpaceModel, stage: str) -> tuple[list, list]:
    """(network params, code params) trained in a stage."""
    net = {"identity": model.identity, "clothing": model.clothing, "shape": model.shape,
           "skinning": model.skinning, "pose": model.pose}[stage]
    codes = {"identity": [model.identity_codes.codes], "clothing": [model.garment_codes.codes]}
    return list(net.parameters()), codes.get(stage, [])


def make_optimizer(groups: list[dict], device: torch.device) -> torch.optim.Adam:
    """Adam over the parameter groups; fused on CUDA (one kernel for every parameter of a step
    instead of a few per tensor: at millisecond steps the launches show)."""
    return torch.optim.Adam(groups, fused=device.type == "cuda")


def learning_rate_factor(step: int, cfg: StageConfig) -> float:
    """Linear warm-up from 1% to 1, then cosine decay to final_lr_factor."""
    if step < cfg.warmup_steps:
        return 0.01 + 0.99 * step / max(cfg.warmup_steps, 1)
    span = max(cfg.steps - cfg.warmup_steps, 1)
    t = min((step - cfg.warmup_steps) / span, 1.0)
    return cfg.final_lr_factor + (1.0 - cfg.final_lr_factor) * 0.5 * (1.0 + math.cos(math.pi * t))


def _subsample(batch: dict[str, torch.Tensor], stage: str, cfg: StageConfig,
               gen: torch.Generator) -> dict[str, torch.Tensor]:
    """Cut every point group down to the configured count (sources may give more points)."""
    groups = POINT_GROUPS[stage]
    for k, (group, keys) in enumerate(groups.items()):
        want = cfg.points if k == 0 else cfg.extra_points
        present = [key for key in keys if key in batch]
        if not present or batch[present[0]].shape[1] <= want:
            continue
        pick = torch.randperm(batch[present[0]].shape[1], generator=gen)[:want]
        for key in present:
            batch[key] = batch[key][:, pick]
    return batch


def host_batches(source, stage: str, cfg: StageConfig, seed: int, segment: int = 0) -> Iterator[dict]:
    """Endless batches of B samples of training segment `segment` (`stream_of`), validated
    once, on the host."""
    gen = torch.Generator().manual_seed(seed)
    it = stream_of(source, segment)
    first = True
    while True:
        samples = [next(it) for _ in range(cfg.batch_objects)]
        if first:
            for s in samples:
                check_sample(stage, s)
            first = False
        yield _subsample(collate(samples), stage, cfg, gen)


def batches(source, stage: str, cfg: StageConfig, device: torch.device, seed: int,
            segment: int = 0) -> Iterator[dict]:
    """`host_batches` on the device. On CUDA they are made two ahead on a background thread in
    pinned memory (`model.train.prefetch`), so the host work overlaps the steps."""
    host = host_batches(source, stage, cfg, seed, segment)
    if device.type != "cuda":
        for batch in host:
            yield {k: v.to(device) for k, v in batch.items()}
        return
    ahead = Prefetched(host, depth=2, pin=True)
    try:
        for batch in ahead:
            yield {k: v.to(device, non_blocking=True) for k, v in batch.items()}
    finally:  # the stream is dropped at every checkpoint step: stop its thread
        ahead.close()


class _NoBar:
    """Stand-in for tqdm where it is not installed (the GPU machine has torch and numpy only)."""

    def __init__(self, it) -> None:
        self.it = it

    def __iter__(self):
        return iter(self.it)

    def set_postfix(self, **_: Any) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(it, desc: str, enabled: bool):
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _NoBar(it)
    return tqdm(it, desc=desc, disable=not enabled, leave=False)


def _takes(fn, name: str) -> bool:
    params = inspect.signature(fn).parameters.values()
    return any(p.name == name or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def points_wanted(stage: str, cfg: StageConfig) -> dict[str, int]:
    """Points per sample of each point group: `points` for the stage's first, `extra_points` else."""
    return {g: (cfg.points if k == 0 else cfg.extra_points) for k, g in enumerate(POINT_GROUPS[stage])}


def hold_records(data: TrainingData, stage: str, cfg: TrainConfig, device: torch.device) -> ResidentRecords | None:
    """The stage's records on `device` when the config holds records there (``resident``), the
    source has them (``records_of``) and they fit ``resident_max_gib``; else None (stream)."""
    if not cfg.holds_records(device.type) or not hasattr(data, "records_of"):
        return None
    records = data.records_of(stage, max_bytes=cfg.resident_max_gib * 2**30)
    return ResidentRecords.build(stage, records, device) if records else None


def _source(data: TrainingData, stage: str, cfg: StageConfig, ranks: ddp.Ranks = ddp.SINGLE):
    """The stage's sample stream for this rank: rank k asks the source for its stream k; a
    source already split by rank (its `rank` and `world_size` are this run's, e.g. ShardData)
    is used as it is; any other takes every world-th sample starting at k."""
    want = points_wanted(stage, cfg)
    if ranks.world > 1 and _takes(data.stage, "stream"):
        return data.stage(stage, points=want, stream=ranks.rank)
    try:
        source = data.stage(stage, points=want)
    except TypeError:  # a source without the points hint
        source = data.stage(stage)
    split = (getattr(data, "rank", None), getattr(data, "world_size", None)) == (ranks.rank, ranks.world)
    if source is None or ranks.world == 1 or split:
        return source
    return _Interleaved(source, ranks.rank, ranks.world)


class _Interleaved:
    """Samples rank, rank + world, rank + 2 world, ... of an endless source (disjoint per rank)."""

    def __init__(self, source, rank: int, world: int) -> None:
        self.source, self.rank, self.world = source, rank, world

    def __iter__(self):
        return self.segment_stream(0)

    def segment_stream(self, segment: int):
        return itertools.islice(stream_of(self.source, segment), self.rank, None, self.world)


def stream_of(source, segment: int) -> Iterator[dict]:
    """The source's samples for training segment `segment` (the steps after checkpoint
    `segment`): its `segment_stream` where it has one (ours do: their own seed per segment),
    else its plain stream restarted."""
    return source.segment_stream(segment) if hasattr(source, "segment_stream") else iter(source)


class _Run:
    """State of one training run (model, device, history, checkpoint bookkeeping)."""

    def __init__(self, cfg: TrainConfig, model: FourSpaceModel, out_dir: Path, device: torch.device,
                 state: dict[str, Any] | None, progress: bool, ranks: ddp.Ranks = ddp.SINGLE) -> None:
        self.cfg, self.model, self.out_dir, self.device, self.ranks = cfg, model, out_dir, device, ranks
        self.progress = progress and ranks.main
        self.state = state or {"stage": "", "step": 0, "completed": [], "history": {}, "summary": {}}

    def checkpoint(self, opt, stage: str, step: int) -> None:
        """Record the position on every rank; rank 0 writes (the replicas are identical)."""
        self.state.update(stage=stage, step=step)
        if self.ranks.main:
            ckpt.save_checkpoint(self.out_dir, self.model, opt, self.state, keep=self.cfg.keep_checkpoints)

    def run_stage(self, stage: str, source, opt_state: dict | None, deadline: float | None,
                  check: Callable[[], None] | None = None, held: ResidentRecords | None = None) -> None:
        """Train one stage from its sample stream `source`, or from its records held on the
        device (`held`, see `hold_records`)."""
        cfg = self.cfg.stage(stage)
        nets, codes = stage_parameters(self.model, stage)
        # 1. Only this stage's parameters take gradients (the frozen networks still pass them
        #    to their inputs: the pose stage differentiates through the body SDF and skinning).
        train_ids = {id(p) for p in nets + codes}
        for p in self.model.parameters():
            p.requires_grad_(id(p) in train_ids)
        groups = [{"params": nets, "lr": cfg.lr, "peak": cfg.lr}]
        if codes:
            groups.append({"params": codes, "lr": cfg.code_lr, "peak": cfg.code_lr})
        opt = make_optimizer(groups, self.device)
        loss = stage_loss(stage, cfg, bf16=self.device.type == "cuda" and self.cfg.amp,
                          compiled=self.cfg.compiles(self.device.type))
        start = 0
        if opt_state is not None and self.state["stage"] == stage:
            opt.load_state_dict(opt_state)
            start = int(self.state["step"])
        history = self.state["history"].setdefault(stage, [])
        data = None
        average_gradients = ddp.GradientAverager(nets + codes, self.ranks)
        # 2. The loop.
        bar = _progress(range(start, cfg.steps), stage, self.progress)
        step, began, terms = start - 1, time.monotonic(), {}
        self.model.train()
        for step in bar:
            for g in opt.param_groups:
                g["lr"] = g["peak"] * learning_rate_factor(step, cfg)
            if data is None or step % self.cfg.checkpoint_every == 0:
                # the batch stream restarts at every checkpoint step, source included, from seeds
                # of that step, so a run resumed from a checkpoint draws the very batches an
                # uninterrupted one does (and every segment draws fresh ones)
                seed = ddp.stream_seed(self.cfg.seed * 1000 + step, self.ranks.rank)
                data = (held.batches(cfg.batch_objects, points_wanted(stage, cfg), seed) if held is not None else
                        batches(source, stage, cfg, self.device, seed, segment=step // self.cfg.checkpoint_every))
            batch = next(data)
            total, terms = loss(self.model, batch)
            opt.zero_grad(set_to_none=True)
            total.backward()
            average_gradients()  # before clipping: every rank clips the same mean gradient
            if cfg.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(nets + codes, cfg.grad_clip)
            opt.step()
            late = deadline is not None and time.monotonic() > deadline
            if step % self.cfg.log_every == 0 or step == cfg.steps - 1:
                if check is not None:
                    check()  # a caller's safety net (e.g. the DAG's timeout) may stop the run here
                # the mean loss over the ranks' batches; the ranks agree on stopping here too
                # (a rank that stopped alone would leave the others waiting in the all-reduce)
                values = [float(total.detach())] + [float(terms[k].detach()) for k in sorted(terms)]
                *values, late_any = ddp.mean_over_ranks(values + [float(late)], self.ranks)
                history.append([step] + values)
                bar.set_postfix(loss=f"{values[0]:.4g}")
                late = late_any > 0
            elif self.ranks.active:
                late = False  # distributed runs check the budget at log steps only
            if (step + 1) % self.cfg.checkpoint_every == 0 and step + 1 < cfg.steps:
                self.checkpoint(opt, stage, step + 1)
            if late:
                break
        bar.close()
        # 3. Stage summary and its closing checkpoint.
        self.state["summary"][stage] = {
            "steps": step + 1, "planned_steps": cfg.steps, "seconds": round(time.monotonic() - began, 3),
            "final_loss": history[-1][1] if history else None,
            "terms": sorted(terms) or self.state["summary"].get(stage, {}).get("terms", []),
            "stopped_by_budget": step + 1 < cfg.steps, "resident_records": held.records if held is not None else 0}
        self.state["completed"].append(stage)
        self.checkpoint(opt, stage, step + 1)
        for p in self.model.parameters():
            p.requires_grad_(True)


def _prepare_out_dir(cfg: TrainConfig, out_dir: Path, resume: bool, write: bool = True) -> dict | None:
    """Check train_config.json and write it (if `write`); the latest checkpoint folder when
    resuming. Every rank checks (each must refuse a mismatch); rank 0 writes, atomically."""
    if write:
        out_dir.mkdir(parents=True, exist_ok=True)
    cfg_file = out_dir / "train_config.json"
    latest = ckpt.latest_checkpoint(out_dir) if resume else None
    if latest is not None and cfg_file.exists():
        old = build_config(TrainConfig, ckpt._load_json(cfg_file))
        if config_to_data(old.model) != config_to_data(cfg.model):
            raise ckpt.CheckpointError(f"{cfg_file}: the model config differs from the one to resume with; "
                                       "use a new out_dir or --no-resume")
    if write:
        write_json_atomic(cfg_file, config_to_data(cfg))
    return latest


def train(cfg: TrainConfig, data: TrainingData, out_dir: str | Path, *, stages: tuple[str, ...] | None = None,
          resume: bool = True, device: str | torch.device = "cpu", budget_s: float | None = None,
          progress: bool = True, distributed: bool | None = None,
          check: Callable[[], None] | None = None) -> TrainResult:
    """Train (or resume) the four-space model in stages.

    Args:
        cfg: the run's config; data: a ``TrainingData`` source (see model.train.data).
        out_dir: checkpoints, the final model and curves.png go here.
        stages: a subset of cfg.stages to run now (default all); completed stages are skipped.
        resume: continue from out_dir's latest checkpoint when there is one.
        device: "cpu" or "cuda[:k]" (under torchrun "cuda": each rank takes GPU LOCAL_RANK);
        budget_s: total seconds, split by each stage's time_share (None: every stage runs its
            steps, so the model depends on the data and seed only, not on the machine's speed).
        check: called every log_every steps; it may raise to stop the run (a wall-clock safety
            net such as the DAG context's check_time), leaving the latest checkpoint to resume.
        distributed: None = data-parallel when launched by torchrun (or a process group
            exists), False = never, True = require it (see model.train.distributed).
    Returns TrainResult; the model is also in out_dir/model.safetensors + model.json.
    """
    ranks, device = ddp.join(device, distributed)
    out_dir = Path(out_dir)
    if device.type == "cuda" and cfg.amp:
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
    latest = _prepare_out_dir(cfg, out_dir, resume, write=ranks.main)
    torch.manual_seed(cfg.seed)
    model, state, opt_state = FourSpaceModel(cfg.model, data.identities, data.garments), None, None
    if latest is not None:
        model, state, opt_state = ckpt.load_checkpoint(latest)
        if model.identity_codes.names != list(data.identities) or model.garment_codes.names != list(data.garments):
            raise ckpt.CheckpointError(f"{latest}: its identities/garments differ from the data's")
    model.to(device)
    ddp.broadcast_model(model, ranks)  # identical replicas, whatever each rank loaded or drew
    run = _Run(cfg, model, out_dir, device, state, progress, ranks)
    todo = [s for s in (stages or cfg.stages) if s not in run.state["completed"]]
    shares = {s: cfg.stage(s).time_share for s in todo}
    started = time.monotonic()
    for k, stage in enumerate(todo):
        source = _source(data, stage, cfg.stage(stage), ranks)
        if source is None:
            run.state["summary"][stage] = {"skipped": "no data for this stage"}
            continue
        deadline = None
        if budget_s is not None:
            left = budget_s - (time.monotonic() - started)
            deadline = time.monotonic() + left * shares[stage] / sum(shares[s] for s in todo[k:])
        run.run_stage(stage, source, opt_state, deadline, check, hold_records(data, stage, cfg, device))
        opt_state = None
    model.eval()
    if ranks.main:
        _write_results(model, out_dir, run.state)
    ddp.barrier(ranks)  # every rank returns once the files exist
    return TrainResult(model=model, out_dir=out_dir, stages=run.state["summary"], history=run.state["history"],
                       rank=ranks.rank)


def _write_results(model: FourSpaceModel, out_dir: Path, state: dict) -> None:
    """The final model, history.json and curves.png."""
    ckpt.save_model(model, out_dir)
    # allow_nan: a diverged loss is recorded as it was (NaN), not hidden by a failed write
    write_json_atomic(out_dir / "history.json", {"columns": _columns(state), "history": state["history"],
                                                 "summary": state["summary"]}, allow_nan=True)
    try:
        from model.train.plot import training_curves_png

        training_curves_png(state["history"], _columns(state), out_dir / "curves.png")
    except ImportError:  # no pillow (GPU machine): history.json still has every curve
        pass


def _columns(state: dict) -> dict[str, list[str]]:
    """Column names of each stage's history rows: step, total, then the sorted terms."""
    return {s: ["step", "total"] + list(v.get("terms", [])) for s, v in state["summary"].items()
            if "terms" in v}
