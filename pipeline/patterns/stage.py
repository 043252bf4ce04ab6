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

Imported files go through imported.imported_box_mesh: validated with the imported seam tolerance
(gathers up to 60%), their panels moved from the file's body frame onto this body by estimated
landmarks (gc_frame.map_onto_body), a lower garment's waistline labelled so the simulator holds it
up (waistline.label_waistline; metric waist_edges). Every box mesh, drafted or imported, then
passes two gates (Rejected with metrics otherwise): no vertex inside the body, and every panel
wrapped around its body part (wrapgate.wrap_issues).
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
    max_vertices: int = doc_field(
        "box-mesh vertex budget (0: none): a garment over it is meshed at the longer edge that fits, so a "
        "sample's simulation cost does not grow with the body's size", 12000)
    clearance: float = doc_field("gap between the placed panels and the body (m)", 0.02)
    stitch_tolerance: float = doc_field("largest relative length difference of stitched edges (drafted patterns)", 0.01)
    imported_stitch_tolerance: float = doc_field(
        "the same for imported files (GarmentCode eases seams and gathers them by up to ~55%, a skirt onto its "
        "waistband; the box mesh spreads the difference evenly along the seam)", 0.6)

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

        if self.bodies_per_design < 0 or self.edge_length <= 0 or self.clearance < 0 or self.max_vertices < 0:
            raise ValueError("bodies_per_design >= 0, edge_length > 0, clearance >= 0 and max_vertices >= 0 "
                             "are required")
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
    """(design dict, pattern) of a sampled or listed design."""
    from . import build_pattern, design_from_dict, sample_designs

    if params["source"] == "sampled":
        design = sample_designs(cfg.design_block(), shared_rng("designs"))[params["index"]]
    else:
        design = design_from_dict(cfg.designs[params["index"]])
    return design.to_dict(), build_pattern(design, measurements)


@register
class Patterns(Stage):
    name = "patterns"
    code_version = "8"  # 8: a vertex budget; 7: imported lower garments get waist labels, graded spacing, 60% gathers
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

        from . import (BoxMeshConfig, PlacementConfig, ValidationConfig, build_box_mesh, landmarks_from_joints,
                       validate_pattern)
        from .imported import imported_box_mesh
        from .wrapgate import wrap_issues

        body = BodyArtifact(inputs["bodies"][0])
        body_v, body_f, _ = read_ply(body.path(body_files.CANONICAL))
        shell = largest_component_faces(body_f)  # the skin: eyes and tongue are separate shells
        landmarks = landmarks_from_joints(POSE_JOINTS, body.joints())
        params = ctx.sample.params
        source = params.get("file")
        imported, info = params["source"] == "garmentcode", {}
        if imported:  # the file's panels sit on its own body: imported_box_mesh moves them onto this one
            if file_sha256(source) != params["sha256"]:
                raise RuntimeError(f"{source} changed since the run was planned; rerun to replan")
            design = {"type": "garmentcode", "file": Path(source).name}
            pattern, box, info = imported_box_mesh(source, body_v, shell, landmarks, cfg)
        else:
            design, pattern = _design_and_pattern(cfg, params, body.measurements, ctx.shared_rng)
            validate_pattern(pattern, ValidationConfig(length_tol=cfg.stitch_tolerance))
            box = build_box_mesh(pattern, body_v, shell, landmarks, BoxMeshConfig(
                edge_length=cfg.edge_length, max_vertices=cfg.max_vertices,
                placement=PlacementConfig(clearance=cfg.clearance)))
        files.write_patterns(ctx.out_dir, design, pattern, box, landmarks)
        wn = igl.winding_number(body_v, shell, box.vertices)
        metrics = {"garment_type": design["type"], "vertices": int(len(box.vertices)), "faces": int(len(box.faces)),
                   "panels": len(box.panel_names), "stitch_pairs": int(len(box.stitch_pairs)),
                   "edge_length": float(box.info["edge_length"]),
                   "min_angle_deg": round(float(min(box.info["min_angle_deg"].values())), 3),
                   "pushed_vertices": int(box.info["pushed_vertices"]), "inside_body": int((wn > 0.5).sum())}
        reasons, wrap_metrics = wrap_issues(pattern, box, landmarks)
        metrics.update(wrap_metrics)
        if imported:
            metrics.update(import_fixes=len(info["import_fixes"]), waist_edges=len(info["waist_edges"]))
        if info.get("frame"):
            frame = info["frame"]
            metrics.update(frame_kind=frame["source_kind"], frame_shift=frame["frame_shift"],
                           frame_scale=frame["frame_scale"])
        if metrics["inside_body"]:
            raise Rejected(f"{metrics['inside_body']} box-mesh vertices start inside the body", metrics)
        if reasons:
            head = f"GarmentCode file '{source}': " if source else ""
            raise Rejected(head + "; ".join(reasons), metrics)
        return metrics
