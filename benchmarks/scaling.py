"""Scaling over the GPUs of one host: draping through the DAG with 1 vs N pinned GPU workers, and
training with 1 vs N data-parallel processes (torchrun). Prints one JSON line.

Figures (baseline in the same run: the 1-worker / 1-process figures):
  drape_samples_per_s_{1,n}: drapes per second of `run_workflow` on a LocalCluster with 1 and N
      GPU workers (`RunOptions(gpus=N)`, each pinned to its GPU), draping k resp. N x k copies of
      a small T-shirt box mesh on the mean Anny body with a fixed frame budget (benchmarks/
      scaling_stage.py), after one warm-up drape per worker (kernel loads, body model).
  train_points_per_s_{1,n}: query points per second of the identity stage of `model.train.train`
      (SIREN, eikonal double backward, Adam), summed over the ranks (global batch = N x objects x
      points), after a warm-up run in the same processes.
  *_efficiency = throughput_N / (N x throughput_1); target >= 0.9 at N = 2.
With one GPU N is 1 and the efficiencies are 1 by definition. With --device cpu the "GPU" workers
are CPU worker processes and torch.distributed uses gloo: an exercise of the code paths whose
numbers say nothing about GPUs (the processes share this machine's cores).

    python benchmarks/scaling.py --device cuda [--gpus N] [--per-gpu 8] [--steps 200]
    python benchmarks/scaling.py --device cpu                 # N = 2 CPU processes, ~1-2 min
    python benchmarks/scaling.py --write-box box.npz          # build the box mesh here (scipy, libigl)
    python benchmarks/scaling.py --box box.npz --device cuda  # on a machine without them

The timing paths need torch, numpy, dask/distributed, anny, warp and newton (libigl and scipy
only to build the box mesh).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "benchmarks"
sys.path[:0] = [str(REPO), str(BENCH)]
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))
# dask workers, isolated tasks and torchrun's processes import the stage module and the repo
os.environ["PYTHONPATH"] = os.pathsep.join([str(BENCH), str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])


# --- drape through the DAG -------------------------------------------------------------------
def _workflow(root: Path, box: str, count: int, frames: int, device: str):
    from pipeline.dag import load_workflow

    root.mkdir(parents=True)
    path = root / "scaling.toml"
    path.write_text(f'[run]\nname = "scaling"\nroot = "{root / "store"}"\nseed = 0\ndevice = "{device}"\n'
                    f'modules = ["scaling_stage"]\n\n[stages.scaling_drape]\nbox = "{box}"\ncount = {count}\n'
                    f'frames = {frames}\n')
    return load_workflow(path)


def drape_throughput(workers: int, count: int, box: str, frames: int, device: str, tmp: Path, repeats: int) -> dict:
    """Drapes per second of `count` samples on a cluster of `workers` GPU (or CPU) workers
    (median over `repeats` runs, each into a fresh store)."""
    from pipeline.dag import RunOptions, run_workflow
    from pipeline.dag.runner import dask_client

    cuda = device.startswith("cuda")
    opts = RunOptions(workers=0, gpus=workers) if cuda else RunOptions(workers=workers)
    quiet = RunOptions(progress=False)
    with dask_client(opts, "cuda" if cuda else "cpu") as client:
        run_workflow(_workflow(tmp / f"warm{workers}", box, workers, 2, device), quiet, client=client)
        times, failed, pids = [], 0, set()
        for r in range(repeats):
            wf = _workflow(tmp / f"run{workers}-{r}", box, count, frames, device)
            t0 = time.perf_counter()
            report = run_workflow(wf, quiet, client=client)
            times.append(time.perf_counter() - t0)
            failed += report["stages"]["scaling_drape"]["failed"]
            pids |= {json.loads(m.read_text())["metrics"]["pid"] for m in (wf.root / "scaling_drape").glob("*/manifest.json")}
    seconds = statistics.median(times)
    return {"samples": count, "seconds": seconds, "per_s": count / seconds, "failed": failed, "workers_used": len(pids)}


# --- data-parallel training ------------------------------------------------------------------
def train_worker(args) -> None:
    """One torchrun process: a warm-up run, then the timed run; rank 0 writes the figures."""
    import torch
    import torch.distributed as dist

    from model.nets.model import ModelConfig
    from model.train.analytic_data import AnalyticDataConfig, make_analytic_data
    from model.train.config import IdentityStage, TrainConfig
    from model.train.small import small_model_config
    from model.train.trainer import train

    torch.set_num_threads(args.threads)
    model = ModelConfig() if args.size == "default" else small_model_config()
    data = make_analytic_data(AnalyticDataConfig(identities=args.objects, garments=1, shapes=1, points=2 * args.points))

    def config(steps: int) -> TrainConfig:
        stage = IdentityStage(steps=steps, batch_objects=args.objects, points=args.points, warmup_steps=1)
        return TrainConfig(model=model, stages=("identity",), identity=stage, checkpoint_every=10 ** 9,
                           keep_checkpoints=1, log_every=steps)

    out = Path(args.train_worker)
    train(config(args.warmup), data, out.with_suffix(".warm"), device=args.device, resume=False, progress=False)
    seconds = []
    for r in range(args.repeats):
        res = train(config(args.steps), data, out.with_suffix(f".run{r}"), device=args.device, resume=False,
                    progress=False)
        seconds.append(res.stages["identity"]["seconds"])  # the loop's time, without set-up and saving
    world = dist.get_world_size()
    if res.rank == 0:
        points = world * args.objects * args.points * args.steps
        out.write_text(json.dumps({"world": world, "seconds": statistics.median(seconds),
                                   "per_s": points / statistics.median(seconds)}))


def train_throughput(nproc: int, args, tmp: Path) -> dict:
    out = tmp / f"train{nproc}.json"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(nproc),
           __file__, "--train-worker", str(out), "--device", args.device, "--size", args.size,
           "--objects", str(args.objects), "--points", str(args.points), "--steps", str(args.steps),
           "--warmup", str(args.warmup), "--threads", str(args.threads), "--repeats", str(args.repeats)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS=str(args.threads)))
    if proc.returncode != 0:
        raise SystemExit(f"torchrun with {nproc} process(es) failed:\n{proc.stderr[-4000:]}")
    return json.loads(out.read_text())


# --- main ------------------------------------------------------------------------------------
def _box(args, tmp: Path) -> tuple[str, int]:
    from pipeline.patterns import BoxMesh

    if args.box:
        return str(Path(args.box).resolve()), len(BoxMesh.read_npz(args.box).vertices)
    from drape import make_box

    from model.body import BodyModel

    box = make_box(BodyModel(device="cpu"), args.edge)
    path = tmp / "box.npz"
    box.write_npz(path)
    return str(path), len(box.vertices)


def _defaults(args) -> None:
    cuda = args.device.startswith("cuda")
    if args.gpus is None:
        import torch

        args.gpus = torch.cuda.device_count() if cuda else 2
    for name, gpu, cpu in (("per_gpu", 8, 2), ("frames", 30, 5), ("edge", 0.012, 0.05), ("size", "default", "small"),
                           ("objects", 8, 2), ("points", 16384, 1024), ("steps", 200, 20), ("warmup", 10, 2)):
        if getattr(args, name) is None:
            setattr(args, name, gpu if cuda else cpu)


def _efficiency(n: int, one: float, many: float) -> float:
    return round(many / (n * one), 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu", help="cuda or cpu")
    ap.add_argument("--gpus", type=int, help="N (default: every GPU; 2 CPU processes with --device cpu)")
    ap.add_argument("--per-gpu", dest="per_gpu", type=int, help="drapes per worker (k; default 8 cuda, 2 cpu)")
    ap.add_argument("--frames", type=int, help="frames per drape phase (default 30 cuda, 5 cpu)")
    ap.add_argument("--edge", type=float, help="box-mesh edge length (m; default 0.012 cuda, 0.05 cpu)")
    ap.add_argument("--box", help="read the box mesh from this .npz instead of building it")
    ap.add_argument("--write-box", help="build the box mesh, write it here and exit")
    ap.add_argument("--size", choices=("default", "small"), help="identity network (default: default cuda, small cpu)")
    ap.add_argument("--objects", type=int, help="objects per batch per process (default 8 cuda, 2 cpu)")
    ap.add_argument("--points", type=int, help="points per object (default 16384 cuda, 1024 cpu)")
    ap.add_argument("--steps", type=int, help="timed training steps (default 200 cuda, 20 cpu)")
    ap.add_argument("--warmup", type=int, help="warm-up training steps (default 10 cuda, 2 cpu)")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads per process")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs; figures are medians")
    ap.add_argument("--skip-drape", action="store_true")
    ap.add_argument("--skip-train", action="store_true")
    ap.add_argument("--train-worker", help=argparse.SUPPRESS)  # internal: one torchrun process
    args = ap.parse_args()
    _defaults(args)
    if args.train_worker:
        train_worker(args)
        return
    if args.write_box:
        from drape import make_box

        from model.body import BodyModel

        make_box(BodyModel(device="cpu"), args.edge).write_npz(args.write_box)
        return
    n = args.gpus
    out = {"benchmark": "scaling", "device": args.device, "n": n, "target_efficiency": 0.9, "repeats": args.repeats,
           "baseline": "1 GPU worker / 1 training process, same run; figures are medians of the repeats"}
    if args.device.startswith("cuda"):
        import torch

        out["device"] = torch.cuda.get_device_name(0)
    with tempfile.TemporaryDirectory(prefix="nabc-scaling-") as tmp_name:
        tmp = Path(tmp_name)
        if not args.skip_drape:
            box, vertices = _box(args, tmp)
            one = drape_throughput(1, args.per_gpu, box, args.frames, args.device, tmp, args.repeats)
            many = one if n == 1 else drape_throughput(n, n * args.per_gpu, box, args.frames, args.device, tmp, args.repeats)
            out.update({"drape_box_vertices": vertices, "drape_frames": 2 * args.frames,
                        "drape_samples_1": one["samples"], "drape_samples_n": many["samples"],
                        "drape_s_1": round(one["seconds"], 2), "drape_s_n": round(many["seconds"], 2),
                        "drape_samples_per_s_1": round(one["per_s"], 3), "drape_samples_per_s_n": round(many["per_s"], 3),
                        "drape_workers_used_n": many["workers_used"], "drape_failed": one["failed"] + many["failed"],
                        "drape_efficiency": _efficiency(n, one["per_s"], many["per_s"])})
        if not args.skip_train:
            one = train_throughput(1, args, tmp)
            many = one if n == 1 else train_throughput(n, args, tmp)
            out.update({"train_network": f"identity ({args.size})", "train_points_per_step_per_rank": args.objects * args.points,
                        "train_steps": args.steps, "train_points_per_s_1": round(one["per_s"]),
                        "train_points_per_s_n": round(many["per_s"]),
                        "train_efficiency": _efficiency(n, one["per_s"], many["per_s"])})
    effs = [out[k] for k in ("drape_efficiency", "train_efficiency") if k in out]
    out["meets_target"] = all(e >= out["target_efficiency"] for e in effs) if n > 1 and effs else None
    print(json.dumps(out))


if __name__ == "__main__":
    main()
