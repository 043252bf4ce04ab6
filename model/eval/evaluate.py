"""Held-out evaluation of a trained model (`nabc model eval MODEL DATASET`).

    report = evaluate(model, "runs/demo/shards/<key>/dataset", "runs/eval", EvalConfig())

For each held-out object (model.eval.heldout) the networks stay frozen and only codes are fitted
(model.eval.fit): a held-out identity's code to its SDF samples, a held-out design's clothing
code to its UDF samples; objects seen in training keep their trained codes. Then, per space:
- identity: the fitted body on the mean shape against the record's surface;
- shape: that body moved to each of its shapes by the shape field, against the shaped surface;
- clothing: the fitted garment on the mean shape against its surface, and its holes: boundary
  loops against the design's openings, the largest hole, whole or not (meshops.hole_report);
- pose: body and garment at the record's shape and pose (deformation fields, collision fix)
  against the posed surface points.
Reference surfaces are the records' own samples: distance samples moved to their closest points
(model.eval.metrics.surface_from_distance_samples) or the stored surface correspondences.

Files in out_dir: eval.json (per-sample metrics, per-space summary with targets), eval.txt (the
same summary as a table) and pictures/<space>_<sample>.png (reconstruction coloured by error |
reference points).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core.config import config_to_data
from core.mesh import boundary_loops
from core.files import write_json_atomic, write_text_atomic
from model.eval.fit import FitConfig, fit_code
from model.eval.heldout import HeldOutSplit, read_held_out
from model.eval.metrics import (
    F_THRESHOLD,
    distance_to_surface,
    local_frames,
    surface_from_distance_samples,
    surface_metrics,
)
from model.extract.grid import GridConfig
from model.extract.meshops import EXTRA_LOOPS, MAX_HOLE_M2, hole_report
from model.generate import compose
from model.nets.model import FourSpaceModel

SPACES = ("identity", "shape", "clothing", "pose")

#: The issue's targets (mean chamfer, cm) per space, and the "whole garment" bar of the clothing
#: space: no more boundary loops than the design's openings + EXTRA_LOOPS, none of the extra ones
#: larger than MAX_HOLE_M2 (hole_report; the F-score is its own column).
CHAMFER_TARGET_CM = {"identity": 0.5, "shape": 0.5, "clothing": 1.0, "pose": 1.5}
WHOLE_GARMENT = {"extra_loops": EXTRA_LOOPS, "max_hole_cm2": MAX_HOLE_M2 * 1e4}

#: Summary columns: metric -> format.
COLUMNS = {"chamfer_cm": "{:.3f}", "pred_to_ref_cm": "{:.3f}", "ref_to_pred_cm": "{:.3f}",
           "normal_consistency": "{:.3f}", "f_score": "{:.3f}", "largest_component": "{:.3f}"}


@dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """Settings of ``evaluate``."""

    fit: FitConfig = field(default_factory=FitConfig)
    """Code fitting (steps, samples per step, learning rate)."""
    resolution: int = 128
    """Extraction grid points along the longest side."""
    metric_samples: int = 20000
    """Area samples drawn on each reconstruction for the metrics."""
    max_per_space: int = 16
    """At most this many samples per space (the first in dataset order)."""
    pictures: bool = True
    """Write pictures/<space>_<sample>.png."""
    picture_size: int = 320
    """Picture height (pixels)."""


class _Codes:
    """Codes of named objects: the trained one where the model knows the name, else fitted once
    to the held-out samples and cached."""

    def __init__(self, model: FourSpaceModel, split: HeldOutSplit, cfg: FitConfig) -> None:
        self.model, self.split, self.cfg = model, split, cfg
        self.fitted: dict[str, dict[str, Any]] = {}
        self._cache: dict[tuple[str, str], torch.Tensor] = {}

    def _table(self, space: str):
        return self.model.identity_codes if space == "identity" else self.model.garment_codes

    def code(self, space: str, name: str) -> torch.Tensor:
        """(1, D) code of identity/design `name`; ValueError when it is neither trained nor held
        out with samples to fit."""
        key = (space, name)
        if key in self._cache:
            return self._cache[key]
        table = self._table(space)
        if name in table.names:
            code = table.codes[table.names.index(name)][None].detach()
        else:
            code = self._fit(space, name)
        self._cache[key] = code
        return code

    def _fit(self, space: str, name: str) -> torch.Tensor:
        records = self.split.identities if space == "identity" else self.split.designs
        if name not in records:
            raise ValueError(f"{self.split.root}: {space} {name!r} is neither in the model nor held out with samples "
                             "to fit its code (was the model trained on another dataset?)")
        rec, dev = records[name], self.model.device
        pts = torch.as_tensor(rec.arrays["points"], device=dev)
        if space == "identity":
            target = torch.as_tensor(rec.arrays["sdf"], device=dev)
            decode = self.model.body_sdf
        else:
            target = torch.as_tensor(rec.arrays["udf"], device=dev)
            z_i = self.code("identity", rec.labels["identity"]) if self.model.cfg.clothing.identity_code_dim else None
            decode = lambda x, z: self.model.garment_udf(x, z, z_i)  # noqa: E731
        init = self._table(space).codes.detach().mean(0, keepdim=True)
        started = time.monotonic()
        code, losses = fit_code(decode, pts, target, init, self.cfg)
        self.fitted[f"{space}/{name}"] = {"steps": self.cfg.steps, "first_loss": losses[0] if losses else None,
                                          "final_loss": losses[-1] if losses else None,
                                          "seconds": round(time.monotonic() - started, 2)}
        return code


def _face_errors(vertices: np.ndarray, faces: np.ndarray, ref: np.ndarray, ref_normals: np.ndarray,
                 spacing: np.ndarray) -> np.ndarray:
    """(F,) distance (m) from each face's centroid to the reference surface, measured as the
    metrics measure it (`distance_to_surface`)."""
    if len(faces) == 0:
        return np.zeros(0)
    return distance_to_surface(np.asarray(vertices, np.float64)[faces].mean(1), ref, ref_normals, spacing)[0]


class _Evaluator:
    def __init__(self, model: FourSpaceModel, split: HeldOutSplit, out_dir: Path, cfg: EvalConfig) -> None:
        self.model, self.split, self.out, self.cfg = model, split, out_dir, cfg
        self.grid = GridConfig(resolution=cfg.resolution)
        self.codes = _Codes(model, split, cfg.fit)
        self._bodies: dict[str, compose.Mesh] = {}
        self._garments: dict[tuple[str, str], compose.Mesh] = {}

    # canonical meshes, extracted once per object
    def body(self, identity: str) -> compose.Mesh:
        if identity not in self._bodies:
            self._bodies[identity] = compose.body_mesh(self.model, self.codes.code("identity", identity), self.grid)
        return self._bodies[identity]

    def garment(self, design: str, identity: str) -> compose.Mesh:
        z_i = self.codes.code("identity", identity) if self.model.cfg.clothing.identity_code_dim else None
        key = (design, identity if z_i is not None else "")
        if key not in self._garments:
            self._garments[key] = compose.garment_mesh(self.model, self.codes.code("clothing", design), self.grid, z_i)
        return self._garments[key]

    def measure(self, space: str, name: str, meshes: list[compose.Mesh], ref: np.ndarray,
                ref_normals: np.ndarray | None) -> dict[str, Any]:
        v, f = compose.union_meshes(meshes)
        row = {"space": space, "sample": name, "reference_points": int(len(ref)), "faces": int(len(f)),
               **surface_metrics(v, f, ref, ref_normals, n=self.cfg.metric_samples, seed=self.cfg.fit.seed)}
        if self.cfg.pictures and len(ref):  # no reference surface: the row says so (chamfer inf), no picture
            from model.generate.render import render_comparison_png

            stem = name.replace("/", "_")
            estimated, spacing = local_frames(ref)
            normals = estimated if ref_normals is None else ref_normals
            path = render_comparison_png(meshes, [_face_errors(*m, ref, normals, spacing) for m in meshes], ref,
                                         self.out / "pictures" / f"{space}_{stem}.png", self.cfg.picture_size)
            row["picture"] = str(path.relative_to(self.out))
        return row

    def identity_rows(self) -> list[dict]:
        rows = []
        for name, rec in list(self.split.identities.items())[:self.cfg.max_per_space]:
            ref, normals = surface_from_distance_samples(rec.arrays["points"], rec.arrays["sdf"], rec.arrays["gradient"],
                                                         below=0.05)
            rows.append(self.measure("identity", name, [self.body(name)], ref, normals))
        return rows

    def shape_rows(self) -> list[dict]:
        rows = []
        for (identity, shape), rec in list(self.split.shapes.items())[:self.cfg.max_per_space]:
            v, f = self.body(identity)
            z_i = self.codes.code("identity", identity)
            shaped = compose.deform_vertices(self.model, v, z_i, torch.zeros(1, self.model.cfg.clothing.code_dim),
                                             rec.arrays["beta_s"], None, None)
            ref = rec.arrays["shaped"][rec.arrays["part"] == 0]
            rows.append(self.measure("shape", f"{identity}_{shape}", [(shaped, f)], ref, None))
        return rows

    def clothing_rows(self) -> list[dict]:
        rows = []
        unseen = [(d, r) for d, r in self.split.designs.items() if d not in self.model.garment_codes.names]
        for design, rec in unseen[:self.cfg.max_per_space]:
            keep = rec.arrays["udf"] < 0.999 * self.split.clip  # clipped samples are not exact distances
            ref, normals = surface_from_distance_samples(rec.arrays["points"][keep], rec.arrays["udf"][keep],
                                                         rec.arrays["gradient"][keep], below=self.split.clip)
            garment = self.garment(design, rec.labels["identity"])
            row = self.measure("clothing", design, [garment], ref, normals)
            openings = self.split.openings.get(design)
            if openings is None:  # a dataset made before the index listed openings: loops only
                row.update(boundary_loops=boundary_loops(garment[1]), openings=None, whole=None)
            else:
                row.update(hole_report(*garment, openings))
            rows.append(row)
        return rows

    def pose_rows(self) -> list[dict]:
        rows = []
        for rec in self.split.poses[:self.cfg.max_per_space]:
            identity, design = rec.labels["identity"], rec.labels["garment"]
            a = rec.arrays
            sample = compose.clothed_body(self.model, self.codes.code("identity", identity),
                                          self.codes.code("clothing", design), a["beta_s"], a["theta"],
                                          a["rest_joints"], self.grid,
                                          canonical=(self.body(identity), self.garment(design, identity)))
            row = self.measure("pose", rec.sample_id, [sample.body, sample.garment], a["posed"], None)
            garment_only = surface_metrics(*sample.garment, a["posed"][a["part"] == 1], n=self.cfg.metric_samples)
            row.update(garment_chamfer_cm=garment_only["chamfer_cm"], garment_f_score=garment_only["f_score"],
                       pushed_out=int(sample.pushed_out))
            rows.append(row)
        return rows


def _mean(values: list[float]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def summarise(rows: list[dict]) -> dict[str, dict[str, Any]]:
    """Per space: sample count, the mean of each metric, the chamfer target and whether the mean
    meets it (and, for garments, how many are whole)."""
    out = {}
    for space in SPACES:
        mine = [r for r in rows if r["space"] == space]
        if not mine:
            continue
        s: dict[str, Any] = {"samples": len(mine), **{k: _mean([r[k] for r in mine]) for k in COLUMNS}}
        s["chamfer_target_cm"] = CHAMFER_TARGET_CM[space]
        s["meets_chamfer_target"] = s["chamfer_cm"] is not None and s["chamfer_cm"] <= CHAMFER_TARGET_CM[space]
        if space == "clothing":
            judged = [r for r in mine if r.get("whole") is not None]
            s["whole"] = sum(bool(r["whole"]) for r in judged)
            s["judged"] = len(judged)
            s["largest_hole_cm2"] = max((r.get("largest_hole_cm2", 0.0) for r in judged), default=None)
        out[space] = s
    return out


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """The per-space summary as a fixed-width text table."""
    head = ["space", "n"] + list(COLUMNS) + ["target_cm", "meets"]
    lines = [head]
    for space, s in summary.items():
        cells = [space, str(s["samples"])]
        cells += ["-" if s[k] is None else fmt.format(s[k]) for k, fmt in COLUMNS.items()]
        meets = "yes" if s["meets_chamfer_target"] else "no"
        if space == "clothing":
            meets += (f" (whole {s['whole']}/{s['judged']})" if s["judged"] else
                      " (holes not judged: the dataset's index lists no openings; rebuild its shards)")
        lines.append(cells + [f"{s['chamfer_target_cm']:.1f}", meets])
    widths = [max(len(row[k]) for row in lines) for k in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in lines) + "\n"


def evaluate(model: FourSpaceModel, dataset: Path | str, out_dir: Path | str,
             cfg: EvalConfig = EvalConfig()) -> dict[str, Any]:
    """Evaluate `model` on the held-out split of the shard dataset at `dataset`; writes
    eval.json, eval.txt and pictures into out_dir and returns the eval.json data. Raises
    model.train.data.DataError when the dataset has no held-out split."""
    split = read_held_out(dataset)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model.eval()
    model.requires_grad_(False)  # frozen networks: only the fitted codes take gradients
    ev = _Evaluator(model, split, out, cfg)
    started = time.monotonic()
    rows = ev.identity_rows() + ev.shape_rows() + ev.clothing_rows() + ev.pose_rows()
    summary = summarise(rows)
    report = {"dataset": str(Path(dataset)), "held_out": split.held_out, "config": config_to_data(cfg),
              "f_threshold_m": F_THRESHOLD, "targets": {"chamfer_cm": CHAMFER_TARGET_CM, "whole_garment": WHOLE_GARMENT},
              "summary": summary, "samples": rows, "fitted_codes": ev.codes.fitted,
              "seconds": round(time.monotonic() - started, 2)}
    write_json_atomic(out / "eval.json", report, allow_nan=True)
    write_text_atomic(out / "eval.txt", summary_table(summary))
    return report
