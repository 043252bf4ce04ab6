"""The drape stage of the scaling benchmark: each sample drapes one box mesh on the mean Anny
body with a fixed frame budget (no settling detection), so every sample does the same work and
samples per second compare across worker counts.

Unlike the product `drape` stage it runs in the worker process (no subprocess per sample) and
keeps the body and the box in a per-process cache: the benchmark measures the simulator and the
DAG, not Python start-up. It asks for a GPU on a CUDA run, so the DAG routes it to the pinned
GPU workers.
"""
from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import replace

from core.config import doc_field
from pipeline.dag.stage import Sample, Stage, register


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScalingDrapeConfig:
    box: str = doc_field("box mesh .npz (benchmarks/drape.py --write-box, or built by scaling.py)")
    count: int = doc_field("number of samples (drapes)")
    frames: int = doc_field("frames of each phase (sewing, then gravity), all simulated", 10)


@functools.lru_cache(maxsize=1)
def _mean_body():
    import numpy as np

    from model.body import BodyModel
    from pipeline.sim import SimBody

    return SimBody.from_model(BodyModel(device="cpu"), np.full(6, 0.5))


@functools.lru_cache(maxsize=4)
def _box(path: str):
    from pipeline.patterns import BoxMesh

    return BoxMesh.read_npz(path)


def fixed_budget(frames: int):
    """DrapeConfig with `frames` sewing frames and `frames` gravity frames, none skipped."""
    from pipeline.sim import DrapeConfig

    cfg = DrapeConfig()
    return replace(cfg, sew=replace(cfg.sew, max_frames=frames, close_frames=max(1, frames // 2), lower_frames=1),
                   settle=replace(cfg.settle, max_frames=frames, min_frames=frames))


@register
class ScalingDrape(Stage):
    name = "scaling_drape"
    code_version = "1"
    Config = ScalingDrapeConfig
    dependencies = ("numpy", "torch", "warp-lang", "newton", "anny")
    uses_gpu = True

    def samples(self, cfg, upstream):
        return [Sample(id=f"d{i:04d}") for i in range(cfg.count)]

    def run(self, cfg, inputs, ctx):
        from pipeline.sim import DrapeItem, drape_batch

        (res,) = drape_batch([DrapeItem(_box(cfg.box), _mean_body())], fixed_budget(cfg.frames), ctx.device)
        # where it ran (the benchmark reports how the samples spread over the workers)
        return {"frames": res.metrics["frames"], "failure": res.failure or "", "pid": os.getpid(),
                "visible": os.environ.get("CUDA_VISIBLE_DEVICES", "")}
