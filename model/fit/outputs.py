"""`nabc model fit`'s files: a fit of one input, written so that it can be looked at, measured and
used again. The folder appears whole or not at all (written beside it, then renamed), so a
failed or killed fit leaves no output that looks complete.

    files = write_fit(out_dir, fit_input, result, meshes, metrics, refined=(body, garment, report))

out_dir/fit_clothed.ply, fit_body.ply, fit_garment.ply   the fitted meshes, in our frame
out_dir/sample.json + pose.npy   the fit as a sample spec for `nabc model edit / animate / generate`
                                 (identity and garment codes, shape, pose; placement in fit.json)
out_dir/fit.json                 the input report (units, axes, facing and how each was decided),
                                 the fitted placement, per-stage losses, and the metrics: chamfer
                                 both ways (cm), normal consistency, F-score at 1 cm; for a depth
                                 map on the surface the camera sees, plus the silhouette IoU and
                                 the depth error inside the mask
out_dir/fit.png                  the fit coloured by its distance to the input | the input points
out_dir/residual.png             depth maps: observed | fitted | fitted - observed inside the mask
out_dir/overlay.png              images (in place of fit.png): the fitted silhouettes over the image |
                                 the parsing against the fit
out_dir/fit_refined_*.ply, fit_refined.png   with the non-rigid refinement (`model.fit.refine`);
                                 fit.json's "refinement" has its metrics before and after (an
                                 image's picture: overlay_refined.png)
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from core.files import replace_folder, write_json_atomic
from model.eval.metrics import distance_to_surface, local_frames, surface_metrics
from model.fit.inputs import FitInput
from model.fit.optimise import FitResult
from model.generate.compose import union_meshes as union

Mesh = tuple[np.ndarray, np.ndarray]
RESIDUAL_RANGE_CM = 5.0  # the residual picture's colour ramp: -5 cm (blue) .. +5 cm (red)


def input_frames(data: FitInput) -> tuple[np.ndarray, np.ndarray]:
    """(normals (N, 3), spacings (N,)) of the input points: its own normals where it has them,
    else estimated (`local_frames`); computed once per fit, shared by its metrics and pictures."""
    normals, spacing = local_frames(data.points)
    return (normals if data.normals is None else data.normals), spacing


def fit_metrics(body: Mesh, garment: Mesh, data: FitInput, reference: np.ndarray | None = None,
                frames: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """Metrics of a clothed fit: surface metrics against `reference` points (default: the input's
    points and normals; `frames`: their `input_frames`, if computed already); for a depth map on
    the faces the camera sees, plus the image metrics (`model.fit.camera.depth_metrics`) against
    the input's depth and mask; for an image, its silhouettes' IoUs (`model.fit.image.image_metrics`)."""
    if data.source == "image":
        from model.fit.image import image_metrics

        return image_metrics(body, garment, data)
    v, f = union([body, garment])
    ref, normals = (data.points, data.normals) if reference is None else (reference, None)
    ref_frames = frames if reference is None else None
    if data.source != "depth":
        return surface_metrics(v, f, ref, normals, ref_frames=ref_frames)
    from model.fit.camera import depth_metrics, render_depth_faces

    depth, face = render_depth_faces(v, f, data.camera)
    seen = np.unique(face[face >= 0])
    m = surface_metrics(v, f[seen], ref, normals, ref_frames=ref_frames) if len(seen) else {}
    return {**m, **depth_metrics(depth, data.depth, data.mask), "faces_seen": int(len(seen))}


def _depth_tone(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(H, W, 3) uint8: near light, far dark, white background."""
    t = np.clip((depth - lo) / max(hi - lo, 1e-9), 0, 1)
    img = np.where((depth > 0)[..., None], (230 - 170 * t)[..., None] * np.ones(3), 255.0)
    return img.astype(np.uint8)


def depth_residual_png(observed: np.ndarray, fitted: np.ndarray, mask: np.ndarray, path: Path | str) -> Path:
    """Observed depth (of the person) | fitted depth | their difference: fitted - observed on the
    mask's pixels the fit covers (blue: the fit is nearer the camera, red: farther, saturating at
    RESIDUAL_RANGE_CM), the mask the fit misses in black, the fit outside the mask in green."""
    from PIL import Image

    obs = np.where(mask, observed, 0.0)
    valid = np.concatenate([obs[obs > 0], fitted[fitted > 0]])
    lo, hi = (np.quantile(valid, [0.01, 0.99]) if len(valid) else (0.0, 1.0))
    both = mask & (fitted > 0) & (obs > 0)
    t = np.clip((fitted - obs) * 100.0 / RESIDUAL_RANGE_CM, -1, 1)
    white = np.full(t.shape + (3,), 255.0)
    red, blue = np.array([215.0, 48.0, 39.0]), np.array([49.0, 54.0, 149.0])
    ramp = np.where((t > 0)[..., None], white + t[..., None] * (red - white), white - t[..., None] * (blue - white))
    res = np.where(both[..., None], ramp, 255.0)
    res[mask & ~(fitted > 0)] = 0.0
    res[~mask & (fitted > 0)] = [60.0, 170.0, 75.0]
    # framed on the person (mask or fit, 8 pixels around), enlarged to at least 360 pixels high
    rows, cols = np.nonzero(mask | (fitted > 0))
    if len(rows):
        r0, r1 = max(rows.min() - 8, 0), min(rows.max() + 9, mask.shape[0])
        c0, c1 = max(cols.min() - 8, 0), min(cols.max() + 9, mask.shape[1])
    else:
        r0, r1, c0, c1 = 0, mask.shape[0], 0, mask.shape[1]
    zoom = max(1, int(np.ceil(360 / (r1 - r0))))
    panels = [_depth_tone(obs, lo, hi), _depth_tone(fitted, lo, hi), res.astype(np.uint8)]
    panels = [p[r0:r1, c0:c1].repeat(zoom, 0).repeat(zoom, 1) for p in panels]
    gap = np.full((panels[0].shape[0], 8, 3), 255, np.uint8)
    path = Path(path)
    Image.fromarray(np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1)).save(path)
    return path


def _write_meshes(out: Path, prefix: str, body: Mesh, garment: Mesh, mesh_format: str = "ply") -> list[Path]:
    from core.meshio import write_mesh

    return [write_mesh(out / f"{prefix}_{name}.{mesh_format}", v, f)
            for name, (v, f) in (("clothed", union([body, garment])), ("body", body), ("garment", garment)) if len(f)]


def _comparison(out: Path, name: str, body: Mesh, garment: Mesh, data: FitInput,
                frames: tuple[np.ndarray, np.ndarray]) -> Path:
    from model.generate.render import render_comparison_png

    normals, spacing = frames
    errors = [distance_to_surface(np.asarray(v, np.float64)[f].mean(1), data.points, normals, spacing)[0]
              if len(f) else np.zeros(0) for v, f in (body, garment)]
    return render_comparison_png([body, garment], errors, data.points, out / name)


def write_fit(out: Path | str, data: FitInput, result: FitResult, body: Mesh, garment: Mesh,
              metrics: dict[str, float], extra: dict[str, Any] | None = None,
              refined: tuple[Mesh, Mesh, dict] | None = None, pushed_out: int = 0,
              frames: tuple[np.ndarray, np.ndarray] | None = None, mesh_format: str = "ply") -> list[Path]:
    """Write the files listed in the module doc into out (replacing a previous fit there);
    refined: the refinement's (body, garment, report with its "after" metrics); frames: the
    input's `input_frames`, if computed already. Returns the final paths."""
    image = data.source == "image"
    frames = input_frames(data) if frames is None and not image else frames
    out = Path(out).resolve()
    tmp = out.parent / f".{out.name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    names = [p.name for p in _write_meshes(tmp, "fit", body, garment, mesh_format)]
    np.save(tmp / "pose.npy", result.theta.astype(np.float32))
    sample = {"identity": result.z_i[0].tolist(), "garment": result.z_c[0].tolist(),
              "shape": result.beta_s.tolist(), "pose": str(out / "pose.npy")}
    names += [write_json_atomic(tmp / "sample.json", sample).name, "pose.npy"]
    report = {"input": data.report, "source": data.source, "metrics": metrics,
              "placement": {"yaw_rad": result.yaw, "translation_m": result.translation.tolist(), "scale": result.scale,
                            "note": "world = scale * R_z(yaw) @ model + translation, in our frame (see input)"},
              "losses": {s: {"first": h[0], "last": h[-1], "steps": len(h)} for s, h in result.history.items() if h},
              "clothing_start": result.clothing_start, "placement_start": result.placement_start,
              "pushed_out": int(pushed_out), **(extra or {})}
    if image:  # no points to colour by distance: the silhouettes over the image
        from model.fit.image import overlay_png

        names.append(overlay_png(body, garment, data, tmp / "overlay.png").name)
    else:
        names.append(_comparison(tmp, "fit.png", body, garment, data, frames).name)
    if data.source == "depth":
        from model.fit.camera import render_depth

        fitted = render_depth(*union([body, garment]), data.camera)
        names.append(depth_residual_png(data.depth, fitted, data.mask, tmp / "residual.png").name)
    if refined is not None:
        rb, rg, rep = refined
        names += [p.name for p in _write_meshes(tmp, "fit_refined", rb, rg, mesh_format)]
        if image:
            from model.fit.image import overlay_png

            names.append(overlay_png(rb, rg, data, tmp / "overlay_refined.png").name)
        else:
            names.append(_comparison(tmp, "fit_refined.png", rb, rg, data, frames).name)
        report["refinement"] = {"before": metrics, **rep,
                                "note": "fit_refined_*.ply move vertex by vertex beyond the codes; sample.json "
                                        "holds the unrefined fit"}
    names.append(write_json_atomic(tmp / "fit.json", report, allow_nan=True).name)
    replace_folder(tmp, out)  # a previous fit: replaced whole, never mixed with this one
    return [out / n for n in names]
