"""Benchmark of cloth draping (Newton VBD on Warp): prints one JSON line per figure set.

Figures for one world: seconds per T-shirt drape (about 5k cloth vertices on the 13,718-vertex
mean Anny body: sew with raised arms, weld, lower the arms, settle), solver steps per second,
frames used, and the quality metrics of the result when libigl is importable (outside the
timing). Baseline in the same run: the same drape with a naive fixed frame budget (no settling
detection: every frame of the budget is simulated), so `speedup_vs_fixed_budget` is what settling
detection saves.

The throughput sweep (`--worlds 1,8,32,128`) drapes N worlds as one model per size and prints,
per size, drapes per hour, the ratio to one world (the baseline, first size of the same run), the
quality pass rate and, on CUDA, the device memory per world. With `--processes P`, P processes
each drape a batch of that size at once on the same device (the figures count all P batches):
whether one batch's host set-up can overlap another's GPU frames. Measured on an H200 it does
not: 4 processes x 8 worlds gave 1,880 drapes/hour against 4,039 for one process of 8 (the
processes' CUDA contexts time-slice the GPU), so the DAG runs one GPU task per GPU.

With `--set DIR` the worlds cycle through K different bodies, each with the default T-shirt made to
measure (`--write-set DIR --count K` builds them here), so the pass rate is a rate over real
variation.

    python benchmarks/drape.py [--device cpu|cuda] [--edge 0.012] [--skip-baseline]
    python benchmarks/drape.py --write-box box.npz       # the mean body's box mesh (needs scipy/libigl)
    python benchmarks/drape.py --write-set tshirts --count 8
    python benchmarks/drape.py --device cuda --set tshirts --worlds 1,8,32,128 --skip-baseline
    python benchmarks/drape.py --device cuda --set tshirts --worlds 8,32 --processes 4 --skip-baseline

The timing path needs numpy, torch, anny, warp and newton only (libigl and scipy build the box
meshes and measure quality; with --box / --set the former is skipped).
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


def make_box(model, edge: float, beta=None):
    """The default T-shirt's box mesh made to measure for the body of shape `beta` (6,) (None: the
    mean body) (pipeline.patterns; needs scipy and libigl)."""
    from model.body.measure import measure
    from model.body.spaces import POSE_JOINTS
    from pipeline.patterns import BoxMeshConfig, build_box_mesh, build_pattern, landmarks_from_joints

    from model.body.threads import one_torch_thread

    with one_torch_thread():  # the body's bytes, hence the drape, must not depend on the thread count
        out = model.mean_body() if beta is None else model.rest(np.asarray(beta, np.float64).reshape(1, -1))
    v = out.rest_vertices[0].double().cpu().numpy()
    j = out.rest_joints[0].double().cpu().numpy()
    pattern = build_pattern(DESIGN, measure(v, model.faces, j))
    return build_box_mesh(pattern, v, model.shell_faces, landmarks_from_joints(POSE_JOINTS, j),
                          BoxMeshConfig(edge_length=edge))


def set_betas(count: int) -> np.ndarray:
    """(count, 6) body shapes of the varied set: the mean body first, then seeded draws in 0.3-0.7."""
    rng = np.random.default_rng(0)
    return np.concatenate([np.full((1, 6), 0.5), rng.uniform(0.3, 0.7, (count - 1, 6))])[:count]


def write_set(model, folder: str, count: int, edge: float) -> None:
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for k, beta in enumerate(set_betas(count)):
        make_box(model, edge, beta).write_npz(out / f"box_{k:03d}.npz")
        np.save(out / f"beta_{k:03d}.npy", beta)


def read_set(model, folder: str):
    """[(box, SimBody)] of a set written by `write_set`."""
    from pipeline.patterns import BoxMesh

    boxes = sorted(Path(folder).glob("box_*.npz"))
    if not boxes:
        raise SystemExit(f"{folder}: no box_*.npz (make it with --write-set {folder})")
    return [(BoxMesh.read_npz(b), SimBody.from_model(model, np.load(b.with_name(b.name.replace("box_", "beta_"))
                                                                     .with_suffix(".npy"))))
            for b in boxes]


def device_memory_high(device: str) -> int | None:
    """Warp's high-water mark of device memory (bytes) on a CUDA device, else None."""
    if not device.startswith("cuda"):
        return None
    import warp as wp

    return int(wp.get_mempool_used_mem_high(device))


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


def _process_worker(set_dir: str, n: int, device: str, barrier, queue) -> None:
    """One of `--processes`: reads the set, warms up, waits for the others, drapes n worlds and
    sends back (start, end, results)."""
    from model.body import BodyModel

    pairs = read_set(BodyModel(device="cpu"), set_dir)
    cfg = DrapeConfig()
    drape_batch([DrapeItem(*pairs[0])], replace(cfg, sew=replace(cfg.sew, max_frames=2, close_frames=1, lower_frames=1),
                settle=replace(cfg.settle, max_frames=2)), device)
    barrier.wait()
    start = time.perf_counter()
    results = drape_batch([DrapeItem(*pairs[k % len(pairs)]) for k in range(n)], cfg, device)
    queue.put((start, time.perf_counter(), results))


def timed_processes(set_dir: str, n: int, processes: int, device: str):
    """(results of every process's batch in order of finishing, wall seconds from the first start
    to the last end): `processes` processes, each draping n worlds of the set at once on `device`
    (host set-up of one overlaps the GPU frames of another). time.perf_counter is system-wide on
    Linux, so the processes' clocks compare."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(processes), ctx.Queue()
    procs = [ctx.Process(target=_process_worker, args=(set_dir, n, device, barrier, queue)) for _ in range(processes)]
    for p in procs:
        p.start()
    out = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return [r for _, _, rs in out for r in rs], max(e for _, e, _ in out) - min(s for s, _, _ in out)


def sweep(pairs, sizes: list[int], cfg: DrapeConfig, device: str, quality_max: int, processes: int = 1,
          set_dir: str | None = None) -> None:
    """One JSON line per world count: drapes/hour, ratio to the first size, pass rate, memory.
    processes > 1: that many processes drape a batch of each size at once (needs set_dir)."""
    base = None
    for n in sizes:
        items = [DrapeItem(*pairs[k % len(pairs)]) for k in range(n)] * processes
        if processes > 1:
            results, seconds = timed_processes(set_dir, n, processes, device)
        else:
            results, seconds = timed(items, cfg, device)
        n *= processes
        per_hour = 3600.0 * n / seconds
        base = base or per_hour
        judged = range(0, n, max(1, n // quality_max))
        passed = [quality(results[k], items[k].body).get("quality_ok") for k in judged]
        mem = device_memory_high(device) if processes == 1 else None  # the processes' own pools are not seen here
        print(json.dumps({"benchmark": "drape_sweep", "device": device, "processes": processes,
                          "worlds": n // processes, "distinct_pairs": len(pairs),
                          "batch_s": round(seconds, 2), "drapes_per_hour": round(per_hour, 1),
                          "vs_first_size": round(per_hour / base, 2),
                          "failures": sum(r.failure is not None for r in results),
                          "quality_pass_rate": (round(sum(bool(p) for p in passed) / len(passed), 3)
                                                if None not in passed else None), "quality_judged": len(passed),
                          "memory_high_mb_per_world": round(mem / n / 2**20, 1) if mem else None,
                          "frames_max": max(r.metrics["frames"] for r in results)}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--worlds", help="throughput sweep: comma-separated world counts, e.g. 1,8,32,128")
    ap.add_argument("--edge", type=float, default=0.012, help="box-mesh edge length (m); 0.012 gives ~5.5k vertices")
    ap.add_argument("--box", help="read the mean body's box mesh from this .npz instead of building it")
    ap.add_argument("--write-box", help="build the box mesh, write it here and exit")
    ap.add_argument("--set", help="sweep over this folder of bodies and their T-shirts (--write-set)")
    ap.add_argument("--write-set", help="build a varied set of --count bodies with their T-shirts here and exit")
    ap.add_argument("--count", type=int, default=8, help="bodies in --write-set")
    ap.add_argument("--quality-max", type=int, default=32, help="judge at most this many worlds per sweep size")
    ap.add_argument("--skip-baseline", action="store_true", help="skip the fixed-budget baseline drape")
    ap.add_argument("--processes", type=int, default=1,
                    help="sweep: this many processes drape a batch of each size at once (needs --set); the "
                         "ratio is then to the first size at this process count")
    args = ap.parse_args()

    from model.body import BodyModel
    from pipeline.patterns import BoxMesh

    model = BodyModel(device="cpu")
    if args.write_box:
        make_box(model, args.edge).write_npz(args.write_box)
        return
    if args.write_set:
        write_set(model, args.write_set, args.count, args.edge)
        return
    cfg = DrapeConfig()
    if args.set:
        pairs = read_set(model, args.set)
    else:
        body = SimBody.from_model(model, np.full(6, 0.5))
        pairs = [(BoxMesh.read_npz(args.box) if args.box else make_box(model, args.edge), body)]
    box, body = pairs[0]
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
    out.update(quality(result, body))
    print(json.dumps(out), flush=True)
    if args.worlds:
        if args.processes > 1 and not args.set:
            raise SystemExit("--processes needs --set (each process reads the set itself)")
        sweep(pairs, [int(n) for n in args.worlds.split(",")], cfg, args.device, args.quality_max, args.processes,
              args.set)


if __name__ == "__main__":
    main()
