"""One fit of an input, as `nabc model fit` and `benchmarks/fit.py` run it: the optimisation
(`optimise.fit_points`), the fitted meshes, their metrics, and optionally the per-vertex
refinement, a layer over the fit whose metrics are reported apart.

    run = fit_input(model, BodyModel(), load_scan("scan.ply"), FitConfig(), refine=100)
    run.metrics["chamfer_cm"], run.refined[2]["after"]["chamfer_cm"]
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from model.fit.depth_terms import DepthTerms
from model.fit.image_terms import ImageTerms
from model.fit.inputs import FitInput
from model.fit.optimise import FitConfig, FitResult, fit_meshes, fit_points
from model.fit.outputs import fit_metrics, input_frames
from model.fit.progress import ProgressFn
from model.fit.refine import RefineConfig, refine_meshes
from model.generate import compose


@dataclass
class FitRun:
    cfg: FitConfig  # as run (a depth input's single yaw candidate included)
    result: FitResult
    meshes: compose.ClothedBody
    metrics: dict[str, float]
    seconds: float  # the optimisation and the meshes (not the metrics)
    frames: tuple[np.ndarray, np.ndarray] | None  # the input's `input_frames` (None with a reference)
    refined: tuple | None = None  # (body, garment, report with "seconds" and "after": its metrics)


def fit_input(model, body, data: FitInput, cfg: FitConfig, *, resolution: int = 128, refine: int = 0,
              seed: int = 0, reference: np.ndarray | None = None, progress: ProgressFn | None = None) -> FitRun:
    """Fit `data` (a scan, a depth map or a parsed image, `model.fit.inputs`) with `cfg`; metrics
    against `reference` points (default: the input itself; an image's metrics are its silhouettes');
    refine > 0 also refines the fitted meshes (an image's toward its silhouettes)."""
    terms = DepthTerms.from_input(data) if data.source == "depth" else None
    image = ImageTerms.from_input(data) if data.source == "image" else None
    if data.source != "scan":  # the camera sees the person's front (or back, as read): no turned-round candidate
        cfg = dataclasses.replace(cfg, yaw_candidates=(0.0,))
    if image is not None:
        cfg = dataclasses.replace(cfg, surface_points=cfg.image_surface_points)
    started = time.monotonic()
    result = fit_points(model, body, data.points, cfg, depth=terms, progress=progress, image=image)
    meshes = fit_meshes(model, body, result, resolution, clothing=cfg.clothing)
    seconds = time.monotonic() - started
    # the input's normals and spacings, shared by every metric and picture (an image has no points)
    frames = input_frames(data) if reference is None and data.source != "image" else None
    run = FitRun(cfg, result, meshes, fit_metrics(meshes.body, meshes.garment, data, reference, frames=frames),
                 seconds, frames)
    if refine:
        started = time.monotonic()
        rb, rg, rep = refine_meshes(meshes.body, meshes.garment, data.points, RefineConfig(steps=refine, seed=seed),
                                    depth=terms, camera=data.camera, image=image)
        run.refined = (rb, rg, {**rep, "seconds": round(time.monotonic() - started, 2),
                                "after": fit_metrics(rb, rg, data, reference, frames=frames)})
    return run
