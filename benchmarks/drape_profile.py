"""Where a batched drape's time goes, per world count: prints one JSON line per count.

Issue 32: on the GPU a frame cost 22 ms at 1 world and 121 ms at 8, so something runs per world.
This drapes N copies of the default T-shirt on the mean body as one model (N = --worlds), with the
settling phase at a fixed frame budget (every world runs the same frames, none retires early
unless --natural), and records
- host: every pipeline.sim / newton / warp function's calls and cumulative seconds, per frame
  (cProfile), the 25 largest;
- device (CUDA): every kernel's launches and device time per frame (torch.profiler's CUDA
  activity sees Warp's kernels, also inside captured graphs), the 25 largest;
and, from the second count on, each entry's ratio to the first count (`vs_first`): the entries
whose per-frame cost grows with N are the per-world terms. Names are shortened to file:function.

    python benchmarks/drape_profile.py --device cuda --worlds 1,8,32 [--frames 60] [--edge 0.012]
    python benchmarks/drape_profile.py --worlds 1,2 --edge 0.03 --frames 10     # CPU rehearsal
"""
from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import pstats
import sys
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))

import numpy as np  # noqa: E402

from pipeline.sim import DrapeConfig, DrapeItem, SimBody, drape_batch  # noqa: E402

#: Host functions kept: those of our cloth code and the two libraries under it.
HOST_PATHS = ("pipeline/sim/", "newton/", "warp/")
TOP = 25


def host_table(prof: cProfile.Profile, frames: int) -> dict[str, dict]:
    """file:function -> {calls, ms per frame (cumulative)} for the TOP heaviest host functions."""
    rows = {}
    for (path, _, name), (_, calls, _, cum, _) in pstats.Stats(prof).stats.items():
        if any(p in path.replace("\\", "/") for p in HOST_PATHS):
            key = f"{Path(path).parent.name}/{Path(path).name}:{name}"
            rows[key] = {"calls_per_frame": round(calls / frames, 2), "ms_per_frame": round(1000 * cum / frames, 3)}
    return dict(sorted(rows.items(), key=lambda kv: -kv[1]["ms_per_frame"])[:TOP])


def device_table(events, frames: int) -> dict[str, dict]:
    """kernel -> {launches per frame, device ms per frame} for the TOP heaviest CUDA kernels."""
    rows = {}
    for e in events:
        t = getattr(e, "self_device_time_total", None) or getattr(e, "self_cuda_time_total", 0)
        if t > 0:
            rows[e.key[:80]] = {"launches_per_frame": round(e.count / frames, 2), "ms_per_frame": round(t / 1000 / frames, 4)}
    return dict(sorted(rows.items(), key=lambda kv: -kv[1]["ms_per_frame"])[:TOP])


def ratios(now: dict[str, dict], first: dict[str, dict], key: str) -> dict[str, float]:
    """Per entry in both tables: now / first of `key` (the growth with the world count)."""
    return {k: round(v[key] / first[k][key], 2) for k, v in now.items() if k in first and first[k][key] > 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--worlds", default="1,8,32", help="comma-separated world counts")
    ap.add_argument("--frames", type=int, default=60, help="settling frames, the same for every world")
    ap.add_argument("--edge", type=float, default=0.012, help="box-mesh edge length (m)")
    ap.add_argument("--box", help="the mean body's box mesh (.npz from benchmarks/drape.py --write-box)")
    ap.add_argument("--natural", action="store_true", help="let settled worlds retire (the product's behaviour)")
    args = ap.parse_args()

    import torch

    from drape import make_box
    from model.body import BodyModel
    from pipeline.patterns import BoxMesh

    model = BodyModel(device="cpu")
    body = SimBody.from_model(model, np.full(6, 0.5))
    box = BoxMesh.read_npz(args.box) if args.box else make_box(model, args.edge)
    cfg = DrapeConfig()
    if not args.natural:
        cfg = replace(cfg, settle=replace(cfg.settle, min_frames=args.frames, max_frames=args.frames))
    drape_batch([DrapeItem(box, body)], replace(cfg, sew=replace(cfg.sew, max_frames=2, close_frames=1, lower_frames=1),
                settle=replace(cfg.settle, min_frames=1, max_frames=2)), args.device)  # warm-up: kernel loads
    cuda = args.device.startswith("cuda")
    first: dict | None = None
    for n in [int(k) for k in args.worlds.split(",")]:
        items = [DrapeItem(box, body) for _ in range(n)]
        host = cProfile.Profile()
        activities = [torch.profiler.ProfilerActivity.CUDA] if cuda else []
        started = time.perf_counter()
        with torch.profiler.profile(activities=activities) if cuda else contextlib.nullcontext() as prof:
            host.enable()
            results = drape_batch(items, cfg, args.device)
            host.disable()
            if cuda:
                torch.cuda.synchronize()
        wall = time.perf_counter() - started
        frames = max(r.metrics["frames"] for r in results)
        row = {"benchmark": "drape_profile", "device": torch.cuda.get_device_name() if cuda else "cpu", "worlds": n,
               "frames": frames, "wall_s": round(wall, 2), "ms_per_frame": round(1000 * wall / frames, 2),
               "failures": sum(r.failure is not None for r in results), "host": host_table(host, frames)}
        if cuda:
            row["device_kernels"] = device_table(prof.key_averages(), frames)
        if first is not None:
            row["host_vs_first"] = ratios(row["host"], first["host"], "ms_per_frame")
            if row.get("device_kernels") and first.get("device_kernels"):
                row["device_vs_first"] = ratios(row["device_kernels"], first["device_kernels"], "ms_per_frame")
        first = first or row
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
