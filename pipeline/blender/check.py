"""The export check (no bpy): re-open a rigged `.glb` with our own glTF reader (core.gltf, core.gltf_pose), pose it
with its own skin and animation at each of the rig's poses, and compare every vertex with our LBS.

    report = check_glb(path, rig, tolerance_m=1e-3)   # {"ok", "max_error_m", "poses": {...}, ...}

The exporter splits and reorders vertices (per-corner attributes), so glTF vertices are matched to
the rig's by rest position (a vertex farther than `match_tol_m` from every rig vertex fails the
check). Pose k of the rig sits at frame k + 1, which Blender's exporter writes at time (k + 1) / fps.
"""
from __future__ import annotations

import numpy as np

from .rig_data import Rig


def check_glb(path, rig: Rig, tolerance_m: float = 1e-3, match_tol_m: float = 1e-5) -> dict:
    """The largest distance (m) per pose and mesh between the .glb's skinning and our LBS, and
    whether every one is within `tolerance_m`; JSON-ready."""
    from scipy.spatial import cKDTree

    from core import gltf
    from core.gltf_pose import posed_meshes

    doc = gltf.read_glb(path)
    found = {pm.name: pm for pm in posed_meshes(doc)}
    missing = [m.name for m in rig.meshes if m.name not in found]
    if missing:
        return _report(False, f"{path}: no mesh node named {missing} (found {sorted(found)})", {}, tolerance_m)
    # 1. Match every glTF vertex to a rig vertex by rest position.
    matches = {}
    for m in rig.meshes:
        dist, idx = cKDTree(m.vertices).query(gltf.from_gltf_axes(found[m.name].rest))
        if len(dist) and dist.max() > match_tol_m:
            return _report(False, f"{path}: mesh {m.name}: a vertex lies {dist.max():.2e} m from every rig vertex "
                           "at rest", {}, tolerance_m)
        if len(np.unique(idx)) != len(m.vertices):
            return _report(False, f"{path}: mesh {m.name}: {len(m.vertices) - len(np.unique(idx))} rig vertices "
                           "are missing from the export", {}, tolerance_m)
        matches[m.name] = idx
    # 2. Pose the export at each pose's time and compare with our LBS.
    ours = rig.posed()
    errors = {}
    for k, pose in enumerate(rig.pose_names):
        posed = {pm.name: pm for pm in posed_meshes(doc, time=(k + 1) / rig.fps)}
        errors[pose] = {m.name: float(np.linalg.norm(gltf.from_gltf_axes(posed[m.name].posed)
                                                     - ours[j][k][matches[m.name]], axis=1).max(initial=0.0))
                        for j, m in enumerate(rig.meshes)}
    worst = max((e for per in errors.values() for e in per.values()), default=0.0)
    ok = worst <= tolerance_m
    reason = "" if ok else f"the .glb posed with its own skin misses our LBS by {worst * 1e3:.2f} mm " \
                           f"(gate {tolerance_m * 1e3:.2f} mm)"
    return _report(ok, reason, errors, tolerance_m)


def _report(ok: bool, reason: str, errors: dict, tolerance_m: float) -> dict:
    # None when nothing was compared (no NaN: manifests are strict JSON)
    worst = max((e for per in errors.values() for e in per.values()), default=None if not ok else 0.0)
    return {"ok": ok, "reason": reason, "max_error_m": worst, "tolerance_m": tolerance_m, "poses": errors}
