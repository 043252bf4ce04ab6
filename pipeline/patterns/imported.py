"""A GarmentCode file onto a body, the whole way to its box mesh: what the `patterns` stage does
with an imported design, in one call a benchmark can make too.

Steps: read (gc_import: our conventions, sub-millimetre edges merged), validate with the imported
seam tolerance (GarmentCode eases and gathers seams on purpose), move the panels onto the body by
estimated landmarks (gc_frame.map_onto_body), label the waistline of a lower garment so the
simulator holds it up (waistline.label_waistline), then the box mesh, whose quality bar is lowered
to 0.8 x the pattern's sharpest convex corner where that is below the default (no triangle at a
sharp tip can beat the tip's own angle). Every error names the file.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .boxmesh import BoxMesh, BoxMeshConfig, build_box_mesh
from .garmentcode import read_garmentcode
from .gc_frame import map_onto_body
from .layout import min_corner_angle
from .model import Pattern, PatternError
from .placement import PlacementConfig
from .validate import ValidationConfig, validate_pattern
from .waistline import label_waistline


def imported_box_mesh(path, body_vertices: np.ndarray, body_faces: np.ndarray, landmarks: Mapping[str, Any],
                      cfg=None) -> tuple[Pattern, BoxMesh, dict[str, Any]]:
    """(pattern on the body, its box mesh, info) of the GarmentCode file at `path`.

    body_vertices (V, 3) metres, body_faces (F, 3): the body's closed skin (Z up, -Y forward);
    landmarks: name -> (3,) (frames.REQUIRED_LANDMARKS); cfg: the `patterns` stage's settings
    (a PatternsConfig, or anything with its edge_length, max_vertices, clearance and imported_stitch_tolerance;
    None: the box mesh's, placement's and validation's defaults). info: "frame" (the fitted frame
    map, gc_frame.map_onto_body), "waist_edges" ([panel, edge, label] labelled here),
    "min_angle" (the quality bar used, deg), "import_fixes" (every change made to the file's
    pattern, also in pattern.meta). Raises PatternError naming the file."""
    edge = BoxMeshConfig().edge_length if cfg is None else cfg.edge_length
    budget = BoxMeshConfig().max_vertices if cfg is None else cfg.max_vertices
    clearance = PlacementConfig().clearance if cfg is None else cfg.clearance
    tol = ValidationConfig().imported_length_tol if cfg is None else cfg.imported_stitch_tolerance
    source = str(path)
    pattern = read_garmentcode(source)
    validate_pattern(pattern, ValidationConfig(imported=True, imported_length_tol=tol),
                     source=source)
    pattern, frame = map_onto_body(pattern, landmarks)
    pattern, waist = label_waistline(pattern, landmarks)
    min_angle = min(BoxMeshConfig().min_angle, 0.8 * min_corner_angle(pattern))
    try:
        box = build_box_mesh(pattern, body_vertices, body_faces, landmarks, BoxMeshConfig(
            edge_length=edge, max_vertices=budget, placement=PlacementConfig(clearance=clearance),
            min_angle=min_angle))
    except PatternError as exc:
        raise PatternError(f"GarmentCode file '{source}': {exc}", exc.issues) from None
    info = {"frame": frame, "waist_edges": [list(w) for w in waist], "min_angle": round(float(min_angle), 3),
            "import_fixes": list(pattern.meta.get("import_fixes", ()))}
    return pattern, box, info
