"""Benchmark of posing draped garments (Newton VBD on Warp): prints one JSON line per world count.

The default T-shirt is draped once on each body of the set (`benchmarks/drape.py --write-set`;
without --set, on the mean body), then posed: every world is one (garment, target pose) pair, the
body moving from the canonical pose to the target over `PoseConfig.frames` frames (more for a
motion whose skin would outrun `PoseConfig.max_skin_speed`) and the cloth settling there. For each
world count N it poses N such pairs (`pose_batch`: pairs of several garments share a model, one
model per motion length) and prints poses per hour, the ratio to the first size of the same
run (the baseline: one world), the quality pass rate (`judge_pose`, at most --quality-max worlds
judged) and, on CUDA, the device memory per world.

    python benchmarks/pose.py [--device cpu|cuda] [--set DIR] [--worlds 1,8,32,128] [--random-poses 8] [--alone 8]

With --alone K the first K worlds of the largest size are posed again one world at a time: the
same worlds' pass rate alone and batched, and each batched world's distance to its own result.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))

import numpy as np  # noqa: E402
from drape import device_memory_high, make_box, read_set  # noqa: E402

from pipeline.sim import DrapeItem, PoseConfig, SimBody, drape_batch  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", help="bodies and their T-shirts (benchmarks/drape.py --write-set)")
    ap.add_argument("--box", help="the mean body's box mesh (.npz) when no --set is given")
    ap.add_argument("--worlds", default="1,4", help="comma-separated world counts, e.g. 1,8,32,128")
    ap.add_argument("--random-poses", type=int, default=8, help="random target poses besides the named ones")
    ap.add_argument("--quality-max", type=int, default=32, help="judge at most this many worlds per size")
    ap.add_argument("--alone", type=int, default=0,
                    help="pose the first K worlds of the largest size one at a time too: their pass rate alone "
                         "and batched, and how far each batched world ends from its own single-world result")
    args = ap.parse_args()

    from model.body import BodyModel
    from model.body.poses import POSE_NAMES, named_pose, random_pose
    from pipeline.patterns import BoxMesh
    from pipeline.sim import judge_pose
    from pipeline.sim.posing import PoseJob, pose_batch

    model = BodyModel(device="cpu")
    if args.set:
        pairs = read_set(model, args.set)
    else:
        box = BoxMesh.read_npz(args.box) if args.box else make_box(model, 0.012)
        pairs = [(box, SimBody.from_model(model, np.full(6, 0.5)))]
    t = time.perf_counter()
    draped = drape_batch([DrapeItem(b, body) for b, body in pairs], device=args.device)
    drape_s = time.perf_counter() - t
    garments = [(r.garment, body) for r, (_, body) in zip(draped, pairs) if r.failure is None]
    if not garments:
        raise SystemExit("no garment draped: nothing to pose")
    thetas = [named_pose(n) for n in POSE_NAMES] + list(random_pose(np.random.default_rng(0), args.random_poses, 0.5))
    cfg = PoseConfig()
    base, last = None, None
    for n in (int(k) for k in args.worlds.split(",")):
        # world k: garment k mod G at pose k mod P, grouped into one job per garment
        chosen: dict[int, dict[str, np.ndarray]] = {}
        for k in range(n):
            chosen.setdefault(k % len(garments), {})[f"p{k:04d}"] = thetas[k % len(thetas)]
        jobs = [PoseJob(garments[g][0], garments[g][1], targets, cfg) for g, targets in chosen.items()]
        t = time.perf_counter()
        frames = pose_batch(jobs, args.device)
        seconds = time.perf_counter() - t
        flat = [(job, f) for job, fs in zip(jobs, frames) for f in fs]
        per_hour = 3600.0 * n / seconds
        base = base or per_hour
        judged = flat[::max(1, len(flat) // args.quality_max)]
        ok = [judge_pose(job.garment, f, model.shell_faces)["ok"] for job, f in judged]
        mem = device_memory_high(args.device)
        print(json.dumps({"benchmark": "pose_sweep", "device": args.device, "worlds": n, "garments": len(jobs),
                          "drape_s": round(drape_s, 2), "batch_s": round(seconds, 2), "poses_per_hour": round(per_hour, 1),
                          "vs_first_size": round(per_hour / base, 2),
                          "failures": sum(f.failure is not None for _, f in flat),
                          "quality_pass_rate": round(sum(ok) / len(ok), 3), "quality_judged": len(ok),
                          "memory_high_mb_per_world": round(mem / n / 2**20, 1) if mem else None,
                          "frames_max": max(f.metrics["frames"] for _, f in flat)}), flush=True)
        last = flat
    if args.alone:
        alone_vs_batched(last[:args.alone], cfg, args.device, model.shell_faces)


def alone_vs_batched(flat, cfg, device: str, body_faces) -> None:
    """The batched worlds `flat` [(job, frame)] posed again one world per model: one JSON line with
    both pass rates over the same worlds and the batched-to-alone vertex distances (issue 32: a
    world's result must not depend on its batch)."""
    from pipeline.sim import judge_pose
    from pipeline.sim.posing import PoseJob, pose_batch

    ok_batched, ok_alone, mean_d, max_d = [], [], [], []
    for job, f in flat:
        (alone,), = pose_batch([PoseJob(job.garment, job.body, {f.name: f.theta}, cfg)], device)
        ok_batched.append(judge_pose(job.garment, f, body_faces)["ok"])
        ok_alone.append(judge_pose(job.garment, alone, body_faces)["ok"])
        d = np.linalg.norm(f.garment_vertices - alone.garment_vertices, axis=1)
        mean_d.append(float(d.mean()))
        max_d.append(float(d.max()))
    print(json.dumps({"benchmark": "pose_alone_vs_batched", "device": device, "worlds": len(flat),
                      "pass_rate_batched": round(sum(ok_batched) / len(flat), 3),
                      "pass_rate_alone": round(sum(ok_alone) / len(flat), 3),
                      "verdicts_differ": sum(a != b for a, b in zip(ok_alone, ok_batched)),
                      "mean_distance_cm_median": round(100 * float(np.median(mean_d)), 3),
                      "mean_distance_cm_max": round(100 * max(mean_d), 3),
                      "max_distance_cm_max": round(100 * max(max_d), 3)}), flush=True)


if __name__ == "__main__":
    main()
