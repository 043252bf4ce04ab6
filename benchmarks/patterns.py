"""Sewing patterns: designs turned into box meshes per second on the real (mean) Anny body.

A fixed set of designs (one per garment type, drawn with a seeded Generator) goes through
build_pattern -> validate_pattern -> build_box_mesh (1 cm edges), repeated; the figure is the
median over repeats of designs / second. Baseline in the same run: the same designs with the
naive triangulation (raw hexagonal lattice + Delaunay, no smoothing, no refinement). Also
per-type seconds (median), the pattern-only rate, and mesh quality (min angle, mean vertices).
Prints one JSON line.
Usage: python benchmarks/patterns.py [--repeats 3] [--edge 0.01]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def load_body():
    """Mean Anny body: vertices, skin faces, landmarks, measurements."""
    from model.body import BodyModel
    from model.body.measure import measure
    from pipeline.patterns import landmarks_from_joints

    model = BodyModel()
    out = model.mean_body()
    v = out.rest_vertices[0].detach().numpy().astype(np.float64)
    j = out.rest_joints[0].detach().numpy().astype(np.float64)
    m = measure(v, model.faces, j)
    keys = ("height", "chest", "waist", "hips", "shoulder_width", "arm_length", "inseam", "neck")
    return v, np.asarray(model.shell_faces, np.int64), landmarks_from_joints(model.joint_names, j), {k: m[k] for k in keys}


def run(designs, body, cfg) -> tuple[float, dict[str, float], list]:
    """Seconds for all designs, seconds per type, meshes."""
    from pipeline.patterns import build_box_mesh, build_pattern, validate_pattern

    v, f, lm, m = body
    per, meshes = {}, []
    t0 = time.perf_counter()
    for d in designs:
        t = time.perf_counter()
        p = build_pattern(d, m)
        validate_pattern(p)
        meshes.append(build_box_mesh(p, v, f, lm, cfg))
        per[d.garment_type] = time.perf_counter() - t
    return time.perf_counter() - t0, per, meshes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--edge", type=float, default=0.01)
    args = ap.parse_args()

    from pipeline.patterns import GARMENT_TYPES, BoxMeshConfig, build_pattern, sample_design, validate_pattern

    body = load_body()
    rng = np.random.default_rng(2024)
    designs = [sample_design(t, rng) for t in GARMENT_TYPES]
    ours = BoxMeshConfig(edge_length=args.edge)
    naive = dataclasses.replace(ours, smoothing_iterations=0, refine_below=0.0, min_angle=0.0)
    results = {"ours": [], "naive": []}
    per_type = {t: [] for t in GARMENT_TYPES}
    for _ in range(args.repeats):
        for name, cfg in (("ours", ours), ("naive", naive)):
            seconds, per, meshes = run(designs, body, cfg)
            results[name].append((seconds, meshes))
            if name == "ours":
                for t, s in per.items():
                    per_type[t].append(s)
    t = time.perf_counter()
    for d in designs * 5:
        validate_pattern(build_pattern(d, body[3]))
    pattern_rate = 5 * len(designs) / (time.perf_counter() - t)
    rate = {k: statistics.median(len(designs) / s for s, _ in v) for k, v in results.items()}
    quality = {k: {"min_angle_deg": round(min(min(m.info["min_angle_deg"].values()) for m in v[-1][1]), 2),
                   "mean_vertices": int(np.mean([len(m.vertices) for m in v[-1][1]])),
                   "pushed_vertices": int(sum(m.info["pushed_vertices"] for m in v[-1][1]))}
               for k, v in results.items()}
    print(json.dumps({
        "benchmark": "patterns", "device": "cpu", "edge_length_m": args.edge, "designs": len(designs),
        "repeats": args.repeats, "designs_per_s": round(rate["ours"], 3),
        "baseline": "naive_lattice_triangulation (no smoothing, no refinement)",
        "baseline_designs_per_s": round(rate["naive"], 3), "ratio_vs_baseline": round(rate["ours"] / rate["naive"], 3),
        "patterns_per_s": round(pattern_rate, 1), "quality": quality,
        "per_type_s": {t: round(statistics.median(s), 3) for t, s in per_type.items()}}))


if __name__ == "__main__":
    main()
