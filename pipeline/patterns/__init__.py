"""Sewing-pattern garments, made to measure for any body, GarmentCode-compatible.

Typical use (a DAG stage):
    designs = sample_designs({"types": ["tshirt", "skirt"], "count": 4}, rng)
    pattern = build_pattern(designs[0], measurements)        # measurement dict, metres
    validate_pattern(pattern)                                 # PatternError naming panel/edge
    mesh = build_box_mesh(pattern, body_v, body_f, landmarks) # landmarks_from_joints(names, joints)
    mesh.write_npz(...); mesh.write_ply(...); write_garmentcode(pattern, ...)
    write_pattern_svg(pattern, ...); write_pattern_png(pattern, ...)

Modules, one job each: model (data classes, JSON), curves (edge geometry), validate, frames
(landmarks and part frames), rotations, ops (mirroring), programs/ (garment programs and their
design dataclasses), sampler, garmentcode + gc_import (interchange), gc_fix + gc_frame +
waistline (imported files onto a body; imported: the whole import in one call), triangulate,
spacing, placement, boxmesh, draw.
"""
from core.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "BoxMesh": "boxmesh", "BoxMeshConfig": "boxmesh", "build_box_mesh": "boxmesh",
    "edge_segment_counts": "boxmesh", "triangulate_pattern": "boxmesh",
    "pattern_svg": "draw", "write_pattern_png": "draw", "write_pattern_svg": "draw",
    "REQUIRED_LANDMARKS": "frames", "complete_landmarks": "frames", "landmarks_from_joints": "frames",
    "nominal_landmarks": "frames",
    "from_garmentcode": "garmentcode", "read_garmentcode": "garmentcode", "to_garmentcode": "garmentcode",
    "write_garmentcode": "garmentcode",
    "Edge": "model", "EdgeRef": "model", "Panel": "model", "Pattern": "model", "PatternError": "model",
    "Placement": "model", "Stitch": "model", "Wrap": "model",
    "PlacementConfig": "placement",
    "GARMENT_TYPES": "programs", "GARMENTS": "programs", "MEASUREMENT_KEYS": "programs", "Design": "programs",
    "build_pattern": "programs", "design_from_dict": "programs",
    "sample_design": "sampler", "sample_designs": "sampler",
    "TriangulationConfig": "triangulate", "TriangulationError": "triangulate",
    "triangulate_polygon": "triangulate",
    "ValidationConfig": "validate", "pattern_issues": "validate", "validate_pattern": "validate",
    "imported_box_mesh": "imported", "label_waistline": "waistline",
})
