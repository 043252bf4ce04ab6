"""Benchmark of the body model: prints one JSON line.

Figures: bodies per second of the full forward (shape + identity + pose -> posed vertices) at
batch 1, 16 and 64 (medians of repeats, no autograd); baselines measured in the same run: 64
batch-1 calls against one batch-64 call, and anny's own forward (104-bone dense LBS) at batch 64;
and the first-build time and size of Anny's cache, built into a temporary directory that is then
deleted (``--skip-build`` skips it, ~1.5 min and ~1 GB on disk).

    python benchmarks/bodies.py [--skip-build] [--repeats 7] [--device cpu]
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from model.body import BodyModel, anny_data, poses, spaces  # noqa: E402


def _median_time(fn, repeats: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _inputs(rng: np.random.Generator, n: int, device: str):
    beta_s = torch.as_tensor(spaces.sample_shapes(rng, n), dtype=torch.float32, device=device)
    beta_i = torch.as_tensor(spaces.sample_identities(rng, n), dtype=torch.float32, device=device)
    theta = torch.as_tensor(poses.random_pose(rng, n), dtype=torch.float32, device=device)
    return beta_s, beta_i, theta


def _anny_baseline(beta_s: torch.Tensor, repeats: int, sync) -> float:
    """Seconds per batch of anny's native forward (all 104 bones, its dense LBS), same device."""
    m = anny_data.build_anny(anny_data.default_cache_dir()).to(beta_s.device, torch.float32)
    pose = torch.eye(4, device=beta_s.device).repeat(len(beta_s), len(m.bone_labels), 1, 1)

    def fn():
        with torch.no_grad():
            m(pose_parameters=pose, phenotype_kwargs=beta_s)
        sync()

    return _median_time(fn, repeats)


def _first_build() -> tuple[float, int]:
    tmp = Path(tempfile.mkdtemp(prefix="anny-build-"))
    try:
        start = time.perf_counter()
        anny_data.build_anny(tmp)
        seconds = time.perf_counter() - start
        size = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return seconds, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-build", action="store_true", help="skip the first-build timing")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    body = BodyModel(device=args.device)
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)

    def run(inputs):
        def fn():
            with torch.no_grad():
                body(*inputs).vertices
            sync()
        return fn

    result = {"benchmark": "bodies", "device": args.device, "torch": torch.__version__,
              "threads": torch.get_num_threads(), "bodies_per_s": {}}
    batch_time = {}
    for batch in (1, 16, 64):
        batch_time[batch] = _median_time(run(_inputs(rng, batch, args.device)), args.repeats)
        result["bodies_per_s"][str(batch)] = round(batch / batch_time[batch], 1)
    singles = [_inputs(rng, 1, args.device) for _ in range(64)]
    loop = _median_time(lambda: [run(x)() for x in singles], max(3, args.repeats // 2), warmup=1)
    result["loop_64x1_s"] = round(loop, 4)
    result["batch_64_s"] = round(batch_time[64], 4)
    result["batch64_speedup_vs_64x1_loop"] = round(loop / batch_time[64], 2)
    anny_s = _anny_baseline(_inputs(rng, 64, args.device)[0], args.repeats, sync)
    result["anny_forward_bodies_per_s_64"] = round(64 / anny_s, 1)
    result["speedup_vs_anny_forward_64"] = round(anny_s / batch_time[64], 2)
    if args.skip_build:
        result["first_build_s"] = None
    else:
        seconds, size = _first_build()
        result["first_build_s"] = round(seconds, 1)
        result["cache_mb"] = round(size / 2**20, 1)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
