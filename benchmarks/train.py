"""Training throughput of each network of the four-space model: query points per second of a
full training step (forward, loss terms with the SDF/UDF spatial gradients, backward, Adam
step), on synthetic batches with the data contract's shapes.

Prints one JSON line per network (identity, clothing, shape, skinning, pose) and one with the
device's measured bf16 matmul peak (CUDA). Variants of the same step, in the same run:

- ``eager_fp32``, the named baseline: the spatial gradients from autograd's double backward,
  fp32 (TF32 off), eager;
- ``eager_bf16``: the same under bf16 autocast + TF32 (the trainer before the analytic gradients);
- ``analytic_bf16``: the networks' written-out gradients (``value_and_gradient``), one backward;
- ``compiled_bf16``: that step through torch.compile (``TrainConfig.compile``), the trainer's
  CUDA default; ``autotuned_bf16`` (--autotune): the same in mode max-autotune-no-cudagraphs.

With --dataset, the data side of a step too: ``host_batch_ms`` (a batch streamed from the shards
on the host: read, draw, collate) against ``resident_batch_ms`` (drawn from the stage's records
held on the benchmark's device, the trainer's CUDA default).

On the CPU the variants are fp32 (the trainer's CPU path) and ``compiled`` only with
--compile. "peak_fraction" = matmul FLOPs of one step (counted by torch.utils.flop_counter's
formulas on the eager step; the compiled one does the same products) / time / measured peak.
Only torch and numpy are imported (no anny/igl/scipy), so it runs on the GPU machine.

    python benchmarks/train.py [--device cuda] [--size default|small] [--points N] [--repeats 5]
                               [--networks identity clothing] [--compile] [--dataset SHARDS]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from model.body.spaces import MEAN_REST_JOINTS  # noqa: E402  (numpy-only module)
from model.nets.model import FourSpaceModel, ModelConfig  # noqa: E402
from model.train.config import TrainConfig  # noqa: E402
from model.train.losses import stage_loss  # noqa: E402
from model.train.trainer import make_optimizer, stage_parameters  # noqa: E402

STAGES = ("identity", "clothing", "shape", "skinning", "pose")


def synthetic_batch(stage: str, b: int, n: int, m: int, device) -> dict[str, torch.Tensor]:
    """A batch with the contract's keys and shapes (values random but plausible)."""
    g = torch.Generator().manual_seed(0)
    pts = lambda k: (torch.rand(b, k, 3, generator=g) - 0.5) * torch.tensor([1.0, 0.6, 1.8])  # noqa: E731
    unit = lambda k: torch.nn.functional.normalize(torch.randn(b, k, 3, generator=g), dim=-1)  # noqa: E731
    obj = torch.arange(b) % 2
    if stage == "identity":
        out = {"object": obj, "points": pts(n), "sdf": torch.randn(b, n, generator=g) * 0.05, "normals": unit(n)}
    elif stage == "clothing":
        out = {"object": obj, "points": pts(n), "udf": torch.rand(b, n, generator=g) * 0.1, "grad": unit(n)}
    elif stage == "shape":
        out = {"points_mean": pts(n), "points_shaped": pts(n), "beta_s": torch.rand(b, 6, generator=g)}
    elif stage == "skinning":
        out = {"points": pts(n), "weights": torch.softmax(torch.randn(b, n, 20, generator=g), -1)}
    else:
        out = {"identity": obj, "garment": obj, "beta_s": torch.rand(b, 6, generator=g),
               "theta": torch.randn(b, 20, 3, generator=g) * 0.2,
               "rest_joints": torch.as_tensor(MEAN_REST_JOINTS, dtype=torch.float32).expand(b, 20, 3).clone(),
               "x_c": pts(n), "x_p": pts(n), "garment_mask": torch.rand(b, n, generator=g) > 0.5,
               "udf_points": pts(m), "udf": torch.rand(b, m, generator=g) * 0.05, "surface_p": pts(m)}
    return {k: v.to(device) for k, v in out.items()}


def stage_config(cfg, stage: str, analytic: bool):
    """The stage's config with its spatial gradients forced analytic or autograd (where it has them)."""
    scfg = cfg.stage(stage)
    return dataclasses.replace(scfg, analytic_gradient=analytic) if hasattr(scfg, "analytic_gradient") else scfg


def make_step(model, stage: str, cfg, batch, device, *, bf16: bool, analytic: bool = True, compiled: bool = False,
              mode: str = "default"):
    """One trainer step of `stage` (loss, backward, Adam) as a closure over a fixed batch."""
    nets, codes = stage_parameters(model, stage)
    ids = {id(p) for p in nets + codes}
    for p in model.parameters():
        p.requires_grad_(id(p) in ids)
    groups = [{"params": nets, "lr": 1e-5}] + ([{"params": codes, "lr": 1e-5}] if codes else [])
    opt = make_optimizer(groups, device)
    loss = stage_loss(stage, stage_config(cfg, stage, analytic), bf16=bf16, compiled=compiled, mode=mode)

    def step():
        # fresh tensors each step, as the trainer's: the double-backward path marks its points
        # requires_grad in place, which must not leak into the other variants' batches
        total, _ = loss(model, {k: v.clone() for k, v in batch.items()})
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
    return step


def gradients(model, stage: str, cfg, batch, *, bf16: bool, analytic: bool, compiled: bool):
    """({term: value}, flat parameter gradient) of one loss evaluation, without a step."""
    nets, codes = stage_parameters(model, stage)
    model.zero_grad(set_to_none=True)
    torch.backends.cuda.matmul.allow_tf32 = bf16
    total, terms = stage_loss(stage, stage_config(cfg, stage, analytic), bf16=bf16, compiled=compiled)(model, {k: v.clone() for k, v in batch.items()})
    total.backward()
    grads = torch.cat([p.grad.flatten().float() for p in nets + codes if p.grad is not None])
    return {k: float(v.detach()) for k, v in terms.items()}, grads


def agreement(model, stage: str, cfg, batch, variant: str) -> dict:
    """How far `variant`'s loss terms and gradient are from the eager fp32 step's (same weights
    and batch): the largest relative term difference and the gradients' cosine."""
    bf16, analytic, compiled = VARIANTS[variant]
    ref_terms, ref = gradients(model, stage, cfg, batch, bf16=False, analytic=False, compiled=False)
    terms, got = gradients(model, stage, cfg, batch, bf16=bf16, analytic=analytic, compiled=compiled)
    worst = max(abs(terms[k] - v) / max(abs(v), 1e-6) for k, v in ref_terms.items())
    return {f"{variant}_max_term_rel_diff": round(worst, 5),
            f"{variant}_grad_cosine": round(float(torch.nn.functional.cosine_similarity(got, ref, dim=0)), 5)}


VARIANTS = {  # name: (bf16, analytic gradients, compiled)
    "eager_fp32": (False, False, False), "eager_bf16": (True, False, False),
    "analytic_fp32": (False, True, False), "analytic_bf16": (True, True, False),
    "compiled_fp32": (False, True, True), "compiled_bf16": (True, True, True),
    "autotuned_bf16": (True, True, "max-autotune-no-cudagraphs")}


def variants_for(device, compile_cpu: bool, autotune: bool = False) -> list[str]:
    if device.type == "cuda":
        return ["eager_fp32", "eager_bf16", "analytic_bf16", "compiled_bf16"] + (["autotuned_bf16"] if autotune else [])
    return ["eager_fp32", "analytic_fp32"] + (["compiled_fp32"] if compile_cpu else [])


def median_seconds(fn, repeats: int, device) -> float:
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    for _ in range(2):
        fn()
    sync()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def step_flops(fn) -> float:
    """FLOPs of one call of fn, by torch.utils.flop_counter's per-op formulas. A bare dispatch
    mode rather than FlopCounterMode: the latter's module tracker (multi-grad hooks) makes the
    double backward's torch.autograd.grad raise "A leaf node was passed to
    _will_engine_execute_node" (torch 2.11/2.13)."""
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils.flop_counter import flop_registry

    class Count(TorchDispatchMode):
        total = 0

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            kwargs = kwargs or {}
            out = func(*args, **kwargs)
            count = flop_registry.get(func._overloadpacket)
            if count is not None:
                Count.total += count(*args, **kwargs, out_val=out)
            return out

    with Count():
        fn()
    return float(Count.total)


def matmul_peak(device, repeats: int) -> float | None:
    """Measured bf16 matmul FLOP/s (8192^3 products) on CUDA; None on the CPU."""
    if device.type != "cuda":
        return None
    a = torch.randn(8192, 8192, device=device, dtype=torch.bfloat16)
    b = torch.randn(8192, 8192, device=device, dtype=torch.bfloat16)
    t = median_seconds(lambda: [a @ b for _ in range(10)], repeats, device)
    return 10 * 2 * 8192 ** 3 / t


def batch_stage_config(stage: str, b: int, n: int):
    """The default stage config with b objects x n points per batch (n // 4 in the other groups)."""
    return dataclasses.replace(TrainConfig().stage(stage), batch_objects=b, points=n, extra_points=n // 4)


def host_batch_ms(root: str, stage: str, b: int, n: int, repeats: int) -> float | None:
    """Median host milliseconds of one trainer batch (`host_batches`: shard reads, draws,
    collation) of b objects x n points from the shard dataset at root; None without records."""
    from model.train.shards import ShardData
    from model.train.trainer import _source, host_batches

    cfg = batch_stage_config(stage, b, n)
    source = _source(ShardData(root), stage, cfg)
    if source is None:
        return None
    it = host_batches(source, stage, cfg, seed=0)
    next(it)
    return 1e3 * median_seconds(lambda: next(it), max(repeats, 10), torch.device("cpu"))


def resident_batch_ms(root: str, stage: str, b: int, n: int, repeats: int, device) -> float | None:
    """Median milliseconds of one batch drawn from the stage's records held on `device`
    (`model.train.resident`, the trainer's CUDA default), the same b x n; None without records."""
    from model.train.resident import ResidentRecords
    from model.train.shards import ShardData
    from model.train.trainer import points_wanted

    records = ShardData(root).records_of(stage)
    if not records:
        return None
    cfg = batch_stage_config(stage, b, n)
    it = ResidentRecords.build(stage, records, device).batches(b, points_wanted(stage, cfg), seed=0)
    next(it)
    return 1e3 * median_seconds(lambda: next(it), max(repeats, 10), device)


def model_config(size: str) -> ModelConfig:
    if size == "default":
        return ModelConfig()
    from model.train.small import small_model_config

    return small_model_config()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--size", choices=("default", "small"), default="default")
    ap.add_argument("--objects", type=int, default=None, help="objects per batch (default 8 cuda, 2 cpu)")
    ap.add_argument("--points", type=int, default=None, help="points per object (default 16384 cuda, 2048 cpu)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--networks", nargs="+", choices=STAGES, default=list(STAGES))
    ap.add_argument("--compile", action="store_true", help="also time the compiled step on the CPU")
    ap.add_argument("--autotune", action="store_true", help="also time torch.compile's max-autotune mode (CUDA)")
    ap.add_argument("--dataset", default="", help="a shard dataset folder: also time the host side of a batch")
    args = ap.parse_args()
    device = torch.device(args.device)
    if args.threads:
        torch.set_num_threads(args.threads)
    cuda = device.type == "cuda"
    b = args.objects or (8 if cuda else 2)
    n = args.points or (16384 if cuda else 2048)
    peak = matmul_peak(device, args.repeats)
    if peak is not None:
        print(json.dumps({"benchmark": "train", "what": "bf16_matmul_peak", "device": torch.cuda.get_device_name(device),
                          "tflops": round(peak / 1e12, 1)}), flush=True)
    cfg = TrainConfig(model=model_config(args.size))
    torch.manual_seed(0)
    model = FourSpaceModel(cfg.model, ["a", "b"], ["c", "d"]).to(device)
    for stage in args.networks:
        batch = synthetic_batch(stage, b, n, n // 4, device)
        row = {"benchmark": "train", "network": stage, "device": str(device), "size": args.size,
               "points_per_step": b * n, "torch": torch.__version__, "baseline": "eager_fp32"}
        flops = {}
        for name in variants_for(device, args.compile, args.autotune):
            bf16, analytic, compiled = VARIANTS[name]
            torch.backends.cuda.matmul.allow_tf32 = bf16
            mode = compiled if isinstance(compiled, str) else "default"
            step = make_step(model, stage, cfg, batch, device, bf16=bf16, analytic=analytic, compiled=bool(compiled),
                             mode=mode)
            t = median_seconds(step, args.repeats, device)
            row[f"{name}_points_per_s"] = round(b * n / t)
            row[f"{name}_step_ms"] = round(1e3 * t, 2)
            if peak is not None:
                key = (bf16, analytic)
                if key not in flops:  # the compiled step does the eager step's products
                    flops[key] = step_flops(make_step(model, stage, cfg, batch, device, bf16=bf16,
                                                      analytic=analytic))
                row[f"{name}_peak_fraction"] = round(flops[key] / t / peak, 4)
                row[f"{name}_step_tflop"] = round(flops[key] / 1e12, 3)
            row[f"{name}_vs_baseline"] = round(row[f"{name}_points_per_s"] / row["eager_fp32_points_per_s"], 2)
        for name in (["eager_bf16", "compiled_bf16"] if cuda else variants_for(device, args.compile)[1:]):
            row.update(agreement(model, stage, cfg, batch, name))
        if args.dataset:  # does the host keep up? (on CUDA the trainer overlaps it with the step)
            row["host_batch_ms"] = host_batch_ms(args.dataset, stage, b, n, args.repeats)
            row["resident_batch_ms"] = resident_batch_ms(args.dataset, stage, b, n, args.repeats, device)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
