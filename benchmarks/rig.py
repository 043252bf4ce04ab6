"""Benchmark of rigged exports (the `rig` stage's work): prints one JSON line.

One dressed body as the stage sees it: a real Anny body (13,718 vertices) and a garment-sized
skinned mesh (its torso shell 1 cm out along the normals, with the body's weights: what canon's
weight transfer gives a tight top), and a 60-frame action (a walk, eased in from the rest pose).
Steps, each a median of --repeats in one Blender process: building the scene (armature, vertex
groups, keyframes), writing .glb, .fbx and .blend, the picture, and the export check (re-reading the
.glb with core.gltf and posing it at every frame against our LBS).

Named baseline, same run: trimesh writing the same two meshes as a static .glb (no skin, no
animation): what a rigless exporter costs, so `glb_vs_baseline` says what the rig adds.

    python benchmarks/rig.py [--frames 60] [--repeats 3]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def dressed_rig(frames: int):
    """The benchmark's rig: body + torso shell, `frames` poses easing from rest into a walk."""
    from core.mesh import vertex_normals
    from model.body.poses import named_pose
    from pipeline.blender.rig_data import Rig, SkinnedMesh
    from pipeline.bodies.artifact import body_model
    from pipeline.bodies.build import build_body

    model = body_model()
    built = build_body(model, np.array([0.3, 0.5, 0.5, 0.6, 0.5, 0.5]), np.zeros(len(model.identity_labels)))
    torso = np.flatnonzero((built.vertices[:, 2] > -0.25) & (built.vertices[:, 2] < 0.3))
    remap = np.full(len(built.vertices), -1)
    remap[torso] = np.arange(len(torso))
    faces = remap[built.faces]
    shell = SkinnedMesh("garment", built.vertices[torso] + 0.01 * vertex_normals(built.vertices, built.faces)[torso],
                        faces[(faces >= 0).all(1)], built.skin_weights[torso])
    ease = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, frames))
    theta = ease[:, None, None] * named_pose("walk")[None]  # scaled axis-angles: a smooth motion
    body = Rig.from_body(built.vertices, built.faces, built.skin_weights, built.joints)
    rig = body.with_motion(theta, np.zeros((frames, 3)), fps=30.0)
    return dataclasses.replace(rig, meshes=[*rig.meshes, shell])


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    import bpy
    import trimesh

    from pipeline.blender import export, scene
    from pipeline.blender.check import check_glb

    rig = dressed_rig(args.frames)
    times: dict[str, list[float]] = {k: [] for k in ("build", "glb", "fbx", "blend", "picture", "check", "baseline")}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for _ in range(args.repeats):
            times["build"].append(_timed(lambda: scene.build_scene(rig))[0])
            for f in ("glb", "fbx", "blend"):
                times[f].append(_timed(lambda f=f: export.WRITERS[f](out / f"rig.{f}"))[0])
            times["picture"].append(_timed(lambda: export.render_views(out / "rig.png", rig.n_poses, 384))[0])
            seconds, report = _timed(lambda: check_glb(out / "rig.glb", rig))
            times["check"].append(seconds)
            static = trimesh.Scene([trimesh.Trimesh(m.vertices, m.faces, process=False) for m in rig.meshes])
            times["baseline"].append(_timed(lambda s=static: s.export(out / "static.glb", file_type="glb"))[0])
        sizes = {f"{f}_bytes": (out / f"rig.{f}").stat().st_size for f in ("glb", "fbx", "blend")}
    med = {k: statistics.median(v) for k, v in times.items()}
    print(json.dumps({
        "benchmark": "rig", "machine": platform.processor() or platform.machine(), "blender": bpy.app.version_string,
        "vertices": int(sum(len(m.vertices) for m in rig.meshes)), "frames": rig.n_poses, "repeats": args.repeats,
        **{f"{k}_s": round(v, 3) for k, v in med.items() if k != "baseline"},
        "rigged_export_s": round(med["build"] + med["glb"] + med["fbx"] + med["blend"], 3),
        "baseline_trimesh_static_glb_s": round(med["baseline"], 3),
        "glb_vs_baseline": round((med["build"] + med["glb"]) / med["baseline"], 1),
        "check_max_error_m": report["max_error_m"], "check_ok": report["ok"], **sizes}))


if __name__ == "__main__":
    main()
