"""Stage `patterns`: per (design, body) a made-to-measure sewing pattern and its box mesh.

Designs come from three sources, in this order of ids: sampled (`d000`...: drawn once per run from
the design block, so design d is the same garment on every body), listed (`x000`...: explicit
`designs` tables) and imported GarmentCode files (`gc000_<file stem>`, used as drawn, not re-sized).

Files per sample:
  design.json        the design (type and parameters) or the imported file's name
  pattern.json       our pattern (metres), lossless
  pattern_gc.json    the same in GarmentCode's specification format (centimetres, Y up)
  pattern.svg/.png   the flat pattern, panels and stitches labelled
  box_mesh.npz       vertices, faces, panel_id, rest_uv, stitch_pairs, ... (see BoxMesh)
  box_mesh.ply       the placed panels (panel_id and uv as vertex properties)

Imported files are validated with the imported seam tolerance and their panels moved from the
file's body frame onto this body by estimated landmarks (gc_frame.map_onto_body). Every box mesh,
drafted or imported, then passes two gates (Rejected with metrics otherwise): no vertex inside the
body, and every panel wrapped around its body part (wrapgate.wrap_issues).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from core.config import doc_field
from core.files import file_sha256
from pipeline import ids
from pipeline.dag.stage import Rejected, Sample, Stage, register

from . import artifact as files


@dataclasses.dataclass(frozen=True, kw_only=True)
class PatternsConfig:
    types: tuple[str, ...] = doc_field("garment types to sample (see pipeline.patterns.GARMENTS) or ['all']",
                                       ("tshirt", "skirt"))
    count: int = doc_field("number of sampled designs", 2)
    weights: tuple[float, ...] = doc_field("relative frequency of each type (empty: equal)", ())
    balanced: bool = doc_field("the same number of sampled designs of every type (+-1), instead of random draws", False)
    params: dict[str, Any] = doc_field(
        "design parameter overrides: name or 'type.name' -> [lo, hi], [choices...] or a value", default_factory=dict)
    designs: tuple[dict[str, Any], ...] = doc_field(
        "listed designs: tables {type = 'skirt', style = 'aline', ...}", ())
    garmentcode: tuple[str, ...] = doc_field("GarmentCode pattern JSON files to import as designs", ())
    bodies_per_design: int = doc_field("0: every design on every body; N: each design on N bodies, spread", 0)
    edge_length: float = doc_field("target box-mesh edge length (m)", 0.01)
    clearance: float = doc_field("gap between the placed panels and the body (m)", 0.02)
    stitch_tolerance: float = doc_field("largest relative length difference of stitched edges (drafted patterns)", 0.01)
    imported_stitch_tolerance: float = doc_field(
        "the same for imported files (GarmentCode eases and gathers seams by up to ~25%)", 0.3)

    def design_block(self) -> dict[str, Any]:
        block: dict[str, Any] = {"types": "all" if self.types == ("all",) else list(self.types), "count": self.count,
                                 "params": dict(self.params)}
        if self.weights:
            block["weights"] = list(self.weights)
        if self.balanced:
            block["balanced"] = True
        return block

    def __post_init__(self) -> None:
        from . import design_from_dict, sample_designs

        if self.bodies_per_design < 0 or self.edge_length <= 0 or self.clearance < 0:
            raise ValueError("bodies_per_design >= 0, edge_length > 0 and clearance >= 0 are required")
        sample_designs(self.design_block(), np.random.default_rng(0))  # checks types, ranges, weights now
        for i, d in enumerate(self.designs):
            try:
                design_from_dict(d)
            except (ValueError, TypeError, KeyError) as exc:
                raise ValueError(f"designs[{i}]: {exc}") from None
        for f in self.garmentcode:
            if not Path(f).is_file():
                raise ValueError(f"garmentcode: no such file {f!r} (paths are relative to the working directory)")


def _design_ids(cfg: PatternsConfig) -> list[tuple[str, dict[str, Any]]]:
    out = [(f"d{i:03d}", {"source": "sampled", "index": i}) for i in range(cfg.count)]
    out += [(f"x{i:03d}", {"source": "listed", "index": i}) for i in range(len(cfg.designs))]
    for i, f in enumerate(cfg.garmentcode):
        # the key follows the file's content, never its path
        digest = file_sha256(f)
        stem = "_".join(p for p in Path(f).stem.split("_") if p)  # ids use '__' as their separator
        out.append((f"gc{i:03d}_{stem}", {"source": "garmentcode", "file": f, "sha256": digest}))
    return out


def _design_and_pattern(cfg: PatternsConfig, params: dict, measurements: dict, shared_rng):
    from . import build_pattern, design_from_dict, read_garmentcode, sample_designs

    if params["source"] == "sampled":
        design = sample_designs(cfg.design_block(), shared_rng("designs"))[params["index"]]
        return design.to_dict(), build_pattern(design, measurements)
    if params["source"] == "listed":
        design = design_from_dict(cfg.designs[params["index"]])
        return design.to_dict(), build_pattern(design, measurements)
    if file_sha256(params["file"]) != params["sha256"]:
        raise RuntimeError(f"{params['file']} changed since the run was planned; rerun to replan")
    return {"type": "garmentcode", "file": Path(params["file"]).name}, read_garmentcode(params["file"])


@register
class Patterns(Stage):
    name = "patterns"
    code_version = "6"  # 6: placement rotations from core.rotations (the last bit of some rotvecs differs)
    Config = PatternsConfig
    inputs = ("bodies",)
    dependencies = ("numpy", "scipy", "libigl")

    def samples(self, cfg: PatternsConfig, upstream) -> list[Sample]:
        bodies = upstream["bodies"]
        out = []
        for d, (design_id, params) in enumerate(_design_ids(cfg)):
            n = cfg.bodies_per_design
            chosen = bodies if n == 0 or n >= len(bodies) else [bodies[(d * n + j) % len(bodies)] for j in range(n)]
            out += [Sample(id=ids.join(design_id, b), inputs={"bodies": (b,)}, params={**params, "design": design_id})
                    for b in chosen]
        return out

    def run(self, cfg: PatternsConfig, inputs, ctx):
        import igl

        from core.mesh import largest_component_faces
        from core.meshio import read_ply
        from model.body.spaces import POSE_JOINTS
        from pipeline.bodies import artifact as body_files
        from pipeline.bodies.artifact import BodyArtifact

        from . import (BoxMeshConfig, PatternError, PlacementConfig, ValidationConfig, build_box_mesh,
                       landmarks_from_joints, validate_pattern)
        from .gc_frame import map_onto_body
        from .layout import min_corner_angle
        from .wrapgate import wrap_issues

        body = BodyArtifact(inputs["bodies"][0])
        measurements = body.measurements
        design, pattern = _design_and_pattern(cfg, ctx.sample.params, measurements, ctx.shared_rng)
        imported = ctx.sample.params["source"] == "garmentcode"
        source = ctx.sample.params.get("file")
        validate_pattern(pattern, ValidationConfig(length_tol=cfg.stitch_tolerance, imported=imported,
                                                   imported_length_tol=cfg.imported_stitch_tolerance), source=source)
        body_v, body_f, _ = read_ply(body.path(body_files.CANONICAL))
        shell = largest_component_faces(body_f)  # the skin: eyes and tongue are separate shells
        landmarks = landmarks_from_joints(POSE_JOINTS, body.joints())
        frame_info = {}
        if imported:  # the file's panels sit on its own body: move them onto this one
            pattern, frame_info = map_onto_body(pattern, landmarks)
        min_angle = BoxMeshConfig().min_angle
        if imported:  # darts end in sharp tips: no triangle there can beat the tip's own angle
            min_angle = min(min_angle, 0.8 * min_corner_angle(pattern))
        try:
            box = build_box_mesh(pattern, body_v, shell, landmarks, BoxMeshConfig(
                edge_length=cfg.edge_length, placement=PlacementConfig(clearance=cfg.clearance), min_angle=min_angle))
        except PatternError as exc:
            if source:
                raise PatternError(f"GarmentCode file '{source}': {exc}", exc.issues) from None
            raise
        files.write_patterns(ctx.out_dir, design, pattern, box, landmarks)
        wn = igl.winding_number(body_v, shell, box.vertices)
        metrics = {"garment_type": design["type"], "vertices": int(len(box.vertices)), "faces": int(len(box.faces)),
                   "panels": len(box.panel_names), "stitch_pairs": int(len(box.stitch_pairs)),
                   "min_angle_deg": round(float(min(box.info["min_angle_deg"].values())), 3),
                   "pushed_vertices": int(box.info["pushed_vertices"]), "inside_body": int((wn > 0.5).sum())}
        reasons, wrap_metrics = wrap_issues(pattern, box, landmarks)
        metrics.update(wrap_metrics)
        if imported:
            metrics["import_fixes"] = len(pattern.meta.get("import_fixes", ()))
        if frame_info:
            metrics.update(frame_kind=frame_info["source_kind"], frame_shift=frame_info["frame_shift"],
                           frame_scale=frame_info["frame_scale"])
        if metrics["inside_body"]:
            raise Rejected(f"{metrics['inside_body']} box-mesh vertices start inside the body", metrics)
        if reasons:
            head = f"GarmentCode file '{source}': " if source else ""
            raise Rejected(head + "; ".join(reasons), metrics)
        return metrics
