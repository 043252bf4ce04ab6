"""Cloth simulation with Newton (VBD solver) on Warp: drape box meshes on bodies, pose them, and
judge the results.

Typical use (DAG stages `drape` and `pose`):
    body = SimBody.from_model(BodyModel(), beta_s)            # posable; or SimBody.static(v, shell_faces)
    result = drape(box_mesh, body, DrapeConfig(), device="cpu")
    result.garment        # welded ClothMesh: vertices (M, 3), faces, face_uv, weld_map (N_box,)
    result.metrics, result.failure
    quality = garment_metrics(result.garment, body.rest_vertices, body.faces)
    ok, reason = check_quality({**result.metrics, **quality}, QualityThresholds())
    frames = pose_garment(result.garment, body, {"walk": named_pose("walk")}, PoseConfig())
    write_drape_png(path, body.rest_vertices, body.faces, result.garment.vertices, result.garment.faces)

Modules, one job each: config (settings dataclasses), garment (cloth meshes, validation,
welding; numpy), motion (posable bodies, pose interpolation, the play-and-settle loop), draping,
posing (`pose_batch`: several garments' poses as one model), holds (held edges, skin attachments,
the long-hanging rule and the gravity-phase model), tethers (long-range limits from the hold),
resolve (the collision-resolution pass before the gate), quality (metrics; libigl), render
(PNG pictures), newton_backend (the only module importing newton: the model, device-side body
motion, graph-captured steps) and monitor (the per-world checks as warp kernels); both are loaded
lazily, so `import pipeline.sim` stays light.
"""
from __future__ import annotations

from importlib import import_module

from .config import (ClothMaterial, ContactConfig, DrapeConfig, GuardConfig, PinConfig, PoseConfig,
                     QualityThresholds, SelfContactConfig, SettleConfig, SewConfig, SolverConfig)
from .garment import ClothMesh, from_box_mesh, validate_body, validate_cloth, weld, weld_groups

_LAZY = {
    "drape": "draping", "drape_batch": "draping", "DrapeItem": "draping", "DrapeResult": "draping",
    "sewing_pose": "draping", "guard_failure": "draping",
    "pose_garment": "posing", "pose_batch": "posing", "PoseJob": "posing", "PoseFrame": "posing",
    "SimBody": "motion", "interpolate_poses": "motion", "skin_points": "motion",
    "garment_metrics": "quality", "check_quality": "quality", "judge_drape": "quality", "judge_pose": "quality", "penetration": "quality",
    "crossing_edges": "quality", "self_intersections": "quality", "stretch": "quality",
    "render_front_back": "render", "write_drape_png": "render", "write_strip_png": "render",
}

__all__ = ["ClothMaterial", "ClothMesh", "ContactConfig", "DrapeConfig", "GuardConfig", "PinConfig", "PoseConfig",
           "QualityThresholds", "SelfContactConfig", "SettleConfig", "SewConfig", "SolverConfig", "from_box_mesh", "validate_body",
           "validate_cloth", "weld", "weld_groups", *sorted(_LAZY)]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
