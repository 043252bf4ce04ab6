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
design dataclasses), sampler, garmentcode + gc_import (interchange), triangulate, placement,
boxmesh, draw.
"""
from .boxmesh import BoxMesh, BoxMeshConfig, build_box_mesh, edge_segment_counts, triangulate_pattern
from .draw import pattern_svg, write_pattern_png, write_pattern_svg
from .frames import REQUIRED_LANDMARKS, complete_landmarks, landmarks_from_joints, nominal_landmarks
from .garmentcode import from_garmentcode, read_garmentcode, to_garmentcode, write_garmentcode
from .model import Edge, EdgeRef, Panel, Pattern, PatternError, Placement, Stitch, Wrap
from .placement import PlacementConfig
from .programs import GARMENT_TYPES, GARMENTS, MEASUREMENT_KEYS, Design, build_pattern, design_from_dict
from .sampler import sample_design, sample_designs
from .triangulate import TriangulationConfig, TriangulationError, triangulate_polygon
from .validate import ValidationConfig, pattern_issues, validate_pattern

__all__ = [
    "BoxMesh", "BoxMeshConfig", "Design", "Edge", "EdgeRef", "GARMENTS", "GARMENT_TYPES", "MEASUREMENT_KEYS",
    "Panel", "Pattern", "PatternError", "Placement", "PlacementConfig", "REQUIRED_LANDMARKS", "Stitch",
    "TriangulationConfig", "TriangulationError", "ValidationConfig", "Wrap", "build_box_mesh", "build_pattern",
    "complete_landmarks", "design_from_dict", "edge_segment_counts", "from_garmentcode", "landmarks_from_joints",
    "nominal_landmarks", "pattern_issues", "pattern_svg", "read_garmentcode", "sample_design", "sample_designs",
    "to_garmentcode", "triangulate_pattern", "triangulate_polygon", "validate_pattern", "write_garmentcode", "write_pattern_png",
    "write_pattern_svg",
]
