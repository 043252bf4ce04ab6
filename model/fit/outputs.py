"""`nabc model fit`'s files: a fit of one input, written so that it can be looked at, measured and
used again.

    files = write_fit(out_dir, fit_input, result, meshes, metrics)

out_dir/fit_clothed.ply, fit_body.ply, fit_garment.ply   the fitted meshes, in our frame
out_dir/sample.json + pose.npy   the fit as a sample spec for `nabc model edit / animate / generate`
                                 (identity and garment codes, shape, pose; placement in fit.json)
out_dir/fit.json                 the input report (units, axes, facing and how each was decided),
                                 the fitted placement, per-stage losses, and the metrics: chamfer
                                 both ways (cm), normal consistency, F-score at 1 cm
out_dir/fit.png                  the fit coloured by its distance to the input | the input points
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from core.files import write_json_atomic
from model.eval.metrics import distance_to_surface, local_frames, surface_metrics
from model.fit.inputs import FitInput
from model.fit.optimise import FitResult
from model.generate.compose import ClothedBody
from model.generate.compose import union_meshes as union


def fit_metrics(fit: ClothedBody, data: FitInput) -> dict[str, float]:
    """Metrics of the clothed fit against the input points (and normals where the input has them)."""
    return surface_metrics(*union([fit.body, fit.garment]), data.points, data.normals)


def write_fit(out: Path | str, data: FitInput, result: FitResult, fit: ClothedBody,
              metrics: dict[str, float], extra: dict[str, Any] | None = None) -> list[Path]:
    """Write the files listed in the module doc; returns their paths."""
    from core.meshio import write_ply
    from model.generate.render import render_comparison_png

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (v, f) in (("clothed", union([fit.body, fit.garment])), ("body", fit.body), ("garment", fit.garment)):
        if len(f):
            paths.append(out / f"fit_{name}.ply")
            write_ply(paths[-1], v, f)
    np.save(out / "pose.npy", result.theta.astype(np.float32))
    sample = {"identity": result.z_i[0].tolist(), "garment": result.z_c[0].tolist(),
              "shape": result.beta_s.tolist(), "pose": str((out / "pose.npy").resolve())}
    paths += [write_json_atomic(out / "sample.json", sample), out / "pose.npy"]
    report = {"input": data.report, "source": data.source, "metrics": metrics,
              "placement": {"yaw_rad": result.yaw, "translation_m": result.translation.tolist(), "scale": result.scale,
                            "note": "world = scale * R_z(yaw) @ model + translation, in our frame (see input)"},
              "losses": {s: {"first": h[0], "last": h[-1], "steps": len(h)} for s, h in result.history.items() if h},
              "pushed_out": int(fit.pushed_out), **(extra or {})}
    paths.append(write_json_atomic(out / "fit.json", report, allow_nan=True))
    normals, spacing = local_frames(data.points)
    if data.normals is not None:
        normals = data.normals
    errors = [distance_to_surface(np.asarray(v, np.float64)[f].mean(1), data.points, normals, spacing)[0]
              if len(f) else np.zeros(0) for v, f in (fit.body, fit.garment)]
    paths.append(render_comparison_png([fit.body, fit.garment], errors, data.points, out / "fit.png"))
    return paths
