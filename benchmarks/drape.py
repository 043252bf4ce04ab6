"""Benchmark of cloth draping (Newton VBD on Warp): prints one JSON line.

Figures: seconds per T-shirt drape (about 5k cloth vertices on the 13,718-vertex mean Anny body:
sew with raised arms, weld, lower the arms, settle), solver steps per second, frames used, and
the quality metrics of the result when libigl is importable (outside the timing). Baseline in the
same run: the same drape with a naive fixed frame budget (no settling detection: every frame of
the budget is simulated), so `speedup_vs_fixed_budget` is what settling detection saves. With
`--worlds N` (N > 1) it also drapes N copies as N worlds of one model and reports drapes per
hour for one world and for the batch, and their ratio (the GPU figure that matters).

    python benchmarks/drape.py [--device cpu|cuda] [--worlds 8] [--edge 0.012] [--skip-baseline]
    python benchmarks/drape.py --write-box box.npz      # make the box mesh here (needs scipy/libigl)
    python benchmarks/drape.py --box box.npz --device cuda --worlds 16   # on a machine without them

The timing path needs numpy, torch, anny, warp and newton only (libigl and scipy are used to
build the box mesh and to measure quality; pass --box to skip the former).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))

import numpy as np  # noqa: E402

from pipeline.sim import DrapeConfig, DrapeItem, SimBody, drape_batch  # noqa: E402

DESIGN = {"type": "tshirt"}  # the default T-shirt: every design field at its default


def make_box(model, edge: float):
    """The T-shirt box mesh on the mean body (pipeline.patterns; needs scipy and libigl)."""
    from model.body.measure import measure
    from model.body.spaces import POSE_JOINTS
    from pipeline.patterns import BoxMeshConfig, build_box_mesh, build_pattern, landmarks_from_joints

    out = model.mean_body()
    v = out.rest_vertices[0].double().cpu().numpy()
    j = out.rest_joints[0].double().cpu().numpy()
    pattern = build_pattern(DESIGN, measure(v, model.faces, j))
    return build_box_mesh(pattern, v, model.shell_faces, landmarks_from_joints(POSE_JOINTS, j),
                          BoxMeshConfig(edge_length=edge))


def timed(items, cfg: DrapeConfig, device: str):
    t = time.perf_counter()
    results = drape_batch(items, cfg, device)
    return results, time.perf_counter() - t


def quality(result, body) -> dict:
    try:
        from pipeline.sim import check_quality, garment_metrics

        q = garment_metrics(result.garment, body.rest_vertices, body.faces)
        ok, reason = check_quality({**result.metrics, **q})
        return {**{k: round(v, 4) if isinstance(v, float) else v for k, v in q.items()}, "quality_ok": ok,
                "quality_reason": reason}
    except ImportError as e:  # no libigl / scipy on this machine
        return {"quality": f"skipped ({e.name} missing)"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--worlds", type=int, default=1, help="also drape this many copies as one batched model")
    ap.add_argument("--edge", type=float, default=0.012, help="box-mesh edge length (m); 0.012 gives ~5.5k vertices")
    ap.add_argument("--box", help="read the box mesh from this .npz instead of building it")
    ap.add_argument("--write-box", help="build the box mesh, write it here and exit")
    ap.add_argument("--skip-baseline", action="store_true", help="skip the fixed-budget baseline drape")
    args = ap.parse_args()

    from model.body import BodyModel
    from pipeline.patterns import BoxMesh

    model = BodyModel(device="cpu")
    if args.write_box:
        make_box(model, args.edge).write_npz(args.write_box)
        return
    box = BoxMesh.read_npz(args.box) if args.box else make_box(model, args.edge)
    body = SimBody.from_model(model, np.full(6, 0.5))
    cfg = DrapeConfig()
    drape_batch([DrapeItem(box, body)], replace(cfg, sew=replace(cfg.sew, max_frames=2, close_frames=1, lower_frames=1),
                settle=replace(cfg.settle, max_frames=2)), args.device)  # warm-up: kernel loads, caches
    (result,), seconds = timed([DrapeItem(box, body)], cfg, args.device)
    m = result.metrics
    steps = m["frames"] * cfg.solver.substeps
    out = {"benchmark": "drape", "device": args.device, "garment": DESIGN["type"], "box_vertices": len(box.vertices),
           "garment_vertices": m["garment_vertices"], "body_vertices": len(body.rest_vertices),
           "s_per_drape": round(seconds, 2), "frames": m["frames"], "sew_frames": m["sew_frames"],
           "settled": m["settled"], "steps_per_s": round(steps / seconds, 2), "failure": result.failure,
           "drapes_per_hour_1_world": round(3600.0 / seconds, 1)}
    if not args.skip_baseline:
        fixed = replace(cfg, settle=replace(cfg.settle, min_frames=cfg.settle.max_frames))
        _, base = timed([DrapeItem(box, body)], fixed, args.device)
        out.update({"baseline_fixed_budget_s": round(base, 2), "speedup_vs_fixed_budget": round(base / seconds, 2)})
    if args.worlds > 1:
        results, batch_s = timed([DrapeItem(box, body)] * args.worlds, cfg, args.device)
        per_hour = 3600.0 * args.worlds / batch_s
        out.update({"worlds": args.worlds, "batch_s": round(batch_s, 2), "drapes_per_hour_batch": round(per_hour, 1),
                    "batch_vs_1_world": round(per_hour / out["drapes_per_hour_1_world"], 2),
                    "batch_failures": sum(r.failure is not None for r in results)})
    out.update(quality(result, body))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
