"""Where a fit's time goes (issue 34's GPU target: a clothed fit of a real scan in 5 s): prints
one JSON line.

One input (a scan file, read as `nabc model fit` reads it, without the pymeshlab clean-up) is
fitted three times: a warm-up and a timed fit with the full budget (--steps; the timed one's
stages clocked through the progress callback: seconds and the median step of each stage), then a
short fit (--profile-steps) under `torch.profiler`, whose operators are summed: the top operators
by their own time on the device and on the host, how many kernels were launched and how many
times the host waited for the device (`aten::_local_scalar_dense`, an `.item()`). The profiled
fit is short because the profiler over a whole fit did not finish in 300 s on an H200. The named
baseline is the timed fit; `profiled_step_over_timed` compares the profiled fit's seconds per
step with the timed fit's (the profiler's distortion, and the start-up the short fit repeats).

    python benchmarks/fit_profile.py MODEL SCAN [--device cuda] [--steps 100 150 120]
        [--profile-steps 10 10 10] [--top 15]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


class StageClock:
    """A progress callback that records when each step ended, and of which stage."""

    def __init__(self, sync) -> None:
        self.sync, self.events = sync, []

    def __call__(self, label: str, step: int, total: int, loss: float) -> None:
        self.sync()
        self.events.append((label, time.perf_counter()))

    def summary(self, started: float) -> dict[str, dict]:
        """{stage label: steps, seconds, median step ms}; a step lasts from the previous step's end
        (whatever its stage: a stage's steps may come in several runs) to its own."""
        ends = np.array([t for _, t in self.events])
        durations = np.diff(np.concatenate([[started], ends]))
        out = {}
        for label in dict.fromkeys(label for label, _ in self.events):
            mine = durations[[k for k, (name, _) in enumerate(self.events) if name == label]]
            out[label] = {"steps": len(mine), "seconds": round(float(mine.sum()), 3),
                          "median_step_ms": round(float(np.median(mine)) * 1e3, 2)}
        return out


def top_ops(averages, key: str, top: int) -> list[dict]:
    """The `top` operators of torch's averaged events by `key` (one of their attributes), in ms and calls."""
    events = sorted(averages, key=lambda e: getattr(e, key, 0.0), reverse=True)[:top]
    return [{"op": e.key[:60], "ms": round(getattr(e, key, 0.0) / 1e3, 2), "calls": e.count} for e in events]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("scan", help="a scan file (nabc model fit's reader; no clean-up)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--steps", type=int, nargs=3, default=(100, 150, 120), metavar=("RIGID", "BODY", "CLOTHED"))
    ap.add_argument("--profile-steps", type=int, nargs=3, default=(10, 10, 10), metavar=("RIGID", "BODY", "CLOTHED"))
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args()

    import torch
    from torch.profiler import ProfilerActivity, profile

    from model.body import BodyModel
    from model.fit import load_scan
    from model.fit.cleanup import CleanupConfig
    from model.fit.optimise import FitConfig
    from model.fit.run import fit_input
    from model.train.checkpoint import load_model

    torch.set_num_threads(args.threads)
    cuda = args.device.startswith("cuda")
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    model, body = load_model(args.model, args.device), BodyModel()
    data = load_scan(args.scan, cleanup=CleanupConfig(enabled=False))
    cfg = FitConfig(clothing=True, steps=dict(zip(("rigid", "body", "clothed"), args.steps)))

    fit_input(model, body, data, cfg, resolution=args.resolution)  # warm-up
    clock = StageClock(sync)
    sync()
    timed_start = started = time.perf_counter()
    timed = fit_input(model, body, data, cfg, resolution=args.resolution, progress=clock)
    sync()
    total = time.perf_counter() - started

    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    short = FitConfig(clothing=True, steps=dict(zip(("rigid", "body", "clothed"), args.profile_steps)))
    with profile(activities=activities) as prof:
        started = time.perf_counter()
        fit_input(model, body, data, short, resolution=args.resolution)
        sync()
        profiled = time.perf_counter() - started
    averages = prof.key_averages()
    count = {e.key: e.count for e in averages}
    out = {"benchmark": "fit_profile", "device": torch.cuda.get_device_name() if cuda else "cpu",
           "threads": args.threads, "input": Path(args.scan).name, "steps": list(args.steps),
           "seconds": round(total, 3), "fit_seconds": round(timed.seconds, 3),
           "chamfer_cm": round(float(timed.metrics["chamfer_cm"]), 3),
           "stages": (stages := clock.summary(timed_start)),
           "outside_steps_seconds": round(total - sum(s["seconds"] for s in stages.values()), 3),
           "profile_steps": list(args.profile_steps),
           "profiled_step_over_timed": round((profiled / sum(args.profile_steps)) / (total / sum(args.steps)), 3),
           "kernel_launches": count.get("cudaLaunchKernel", 0) + count.get("cuLaunchKernel", 0),
           "host_waits": count.get("aten::_local_scalar_dense", 0),
           **({"top_device": top_ops(averages, "self_device_time_total", args.top)} if cuda else {}),
           "top_host": top_ops(averages, "self_cpu_time_total", args.top)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
