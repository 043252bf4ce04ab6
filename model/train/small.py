"""A small model trained on the CPU in minutes, with extracted meshes and pictures: the main job's
model stage and the quickest end-to-end check.

    data, meshes = pipeline.training.demo_data.make_demo_data()   # or shards: ShardData(folder)
    summary = train_small(data, out_dir="runs/small", meshes=meshes)

``data`` is any ``TrainingData`` (shards, an npz folder, the demo data).
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from model.nets.clothing import ClothingConfig
from model.nets.encoding import EncodingConfig
from model.nets.fields import PoseConfig, ShapeConfig, SkinningConfig
from model.nets.mlp import MLPConfig
from model.nets.model import ModelConfig
from model.nets.siren import IdentityConfig
from model.train.config import ClothingStage, IdentityStage, PoseStage, ShapeStage, SkinningStage, TrainConfig


def small_model_config() -> ModelConfig:
    """Networks a 2-core CPU trains in about a minute each (widths 64-128)."""
    def mlp(hidden: int, layers: int, freqs: int) -> MLPConfig:
        return MLPConfig(hidden=hidden, layers=layers, skips=(layers // 2,),
                         encoding=EncodingConfig(frequencies=freqs))
    return ModelConfig(
        identity=IdentityConfig(code_dim=16, hidden=128, layers=3, mapping_hidden=64),
        # relu, 10 octaves: a UDF has a kink on the surface, which relu pieces represent exactly and
        # silu rounds off (measured on the demo shards: silu with 8 octaves left a 3-5 mm floor
        # around the garment, so MeshUDF's face filter dropped faces at random: patches)
        clothing=ClothingConfig(code_dim=16, hidden=128, blocks=3, activation="relu",
                                encoding=EncodingConfig(frequencies=10)),
        shape=ShapeConfig(mlp=mlp(128, 4, 4)), skinning=SkinningConfig(mlp=mlp(128, 4, 6)),
        pose=PoseConfig(mlp=mlp(64, 3, 2)),
        # codes start at 0.1 and learn at 1e-2 (below): with DeepSDF's 0.01 / 1e-3 a few hundred
        # steps leave the codes nearly equal, and the skirt's code drew the t-shirt as well
        code_init_std=0.1)


def small_train_config(scale: float = 1.0) -> TrainConfig:
    """Stage settings of the small run; ``scale`` multiplies every step count."""
    def n(steps: int) -> int:
        return max(2, int(steps * scale))
    common = dict(batch_objects=2, warmup_steps=10, final_lr_factor=0.1)
    return TrainConfig(
        model=small_model_config(),
        # time shares: under a budget the clothing UDF is the slowest to sharpen (measured on
        # the demo shards: 250 steps extract a ragged garment, the identity SDF is within 1 cm
        # after 200), so it gets half the time
        identity=IdentityStage(steps=n(400), points=4096, lr=1e-4, code_lr=1e-2, time_share=0.25, **common),
        # grad_weight 0: the gradient term's double backward triples a CPU step; the default
        # (GPU) config keeps it. 1200 steps of 2048 points beat 600 of 4096 at the same cost:
        # near-surface L1 1.9 mm (from 4.3), every demo garment in one piece, F@1cm 0.85-0.91
        clothing=ClothingStage(steps=n(1200), points=2048, lr=3e-3, code_lr=1e-2, grad_weight=0.0,
                               time_share=0.5, **common),
        shape=ShapeStage(steps=n(200), points=2048, lr=1e-2, time_share=0.08, **common),
        skinning=SkinningStage(steps=n(300), points=4096, lr=3e-3, time_share=0.1, **common),
        pose=PoseStage(steps=n(60), points=1024, extra_points=512, lr=3e-3, time_share=0.07, **common),
        checkpoint_every=200, log_every=5)


def _evaluate(model, data, meshes: dict, out: Path, resolution: int) -> dict[str, Any]:
    """Extract every training identity's body and garment; write PLYs, pictures and metrics."""
    from core.mesh import boundary_loops
    from core.meshio import write_ply
    from model.extract.grid import GridConfig
    from model.eval.metrics import largest_component_share, mesh_samples, surface_metrics
    from model.extract.meshops import chamfer, hole_report
    from model.generate import compose, render

    grid = GridConfig(resolution=resolution)
    metrics: dict[str, Any] = {}
    bodies = [compose.body_mesh(model, model.identity_codes.codes[k:k + 1].detach(), grid)
              for k in range(len(model.identity_codes))]
    garments = [compose.garment_mesh(model, model.garment_codes.codes[g:g + 1].detach(), grid,
                                     model.identity_codes.codes[:1].detach())
                for g in range(len(model.garment_codes))]
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    for name, (v, f), key in [(f"body_{n}", m, f"identity/{k}") for k, (n, m) in enumerate(zip(data.identities, bodies))] + \
                              [(f"garment_{n}", m, f"garment/{n}") for n, m in zip(data.garments, garments)]:
        if len(f):
            write_ply(out / "meshes" / f"{name}.ply", v, f)
        entry = {"vertices": int(len(v)), "faces": int(len(f)), "boundary_loops": boundary_loops(f),
                 "largest_component": largest_component_share(v, f)}
        if key in meshes and len(f):
            entry.update(chamfer(v, f, *meshes[key], n=10000))
            ref, ref_normals = mesh_samples(*meshes[key], n=20000)
            entry["f_score"] = surface_metrics(v, f, ref, ref_normals)["f_score"]
            if name.startswith("garment_"):  # whole: its design's openings (its drape's loops), no holes
                entry.update(hole_report(v, f, boundary_loops(meshes[key][1])))
        metrics[name] = entry
    for g, garment in enumerate(garments):
        render.render_sample_png(bodies[0], garment, out / f"preview_{data.garments[g]}.png")
    return metrics


def train_small(data, out_dir: str | Path = "runs/small", budget_s: float | None = None,
                device: str = "cpu", resolution: int = 128, resume: bool = True,
                progress: bool = False, threads: int | None = 1, scale: float = 1.0,
                meshes: dict | None = None, check=None) -> dict[str, Any]:
    """Train the small model (every stage's steps; or within ``budget_s`` seconds, which makes
    the model depend on the machine's speed), extract and picture it (extraction adds ~10 s per
    mesh at resolution 128). ``check``: see ``trainer.train``.

    Writes into out_dir: the checkpoints and model (see model.train.checkpoint), curves.png,
    meshes/body_<identity>.ply and meshes/garment_<garment>.ply (canonical, mean shape),
    preview_<garment>.png (identity 0 wearing it) and summary.json (times, losses, chamfer
    distances to the training meshes when the data came from ``make_demo_data``).

    scale: multiplies every stage's step count (small_train_config). meshes: reference meshes
    for the chamfer figures, {"identity/<k>": (V, F), "garment/<name>": (V, F)} (the demo data
    brings its own).
    threads: torch CPU threads (None = torch's default). One by default: these networks are so
    small that on a shared machine (other jobs on the cores) OpenMP threads mostly wait for each
    other; measured here, one thread ran a shape step ~10x faster than two.
    """
    import torch

    from model.train.trainer import train

    if threads is not None:
        torch.set_num_threads(threads)

    out = Path(out_dir)
    t0 = time.monotonic()
    meshes = dict(meshes or {})
    if data is None:
        raise ValueError("train_small needs training data (shards, an npz folder or the demo data)")
    t_data = time.monotonic() - t0
    result = train(small_train_config(scale), data, out, device=device, budget_s=budget_s, resume=resume,
                   progress=progress, check=check)
    t_train = time.monotonic() - t0 - t_data
    metrics = _evaluate(result.model, data, meshes, out, resolution)
    summary = {"data_seconds": round(t_data, 2), "train_seconds": round(t_train, 2),
               "extract_seconds": round(time.monotonic() - t0 - t_data - t_train, 2),
               "stages": result.stages, "meshes": metrics,
               "files": sorted(str(p.relative_to(out)) for p in out.rglob("*.p*") if "checkpoints" not in p.parts)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    return summary
