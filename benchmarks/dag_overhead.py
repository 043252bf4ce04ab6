"""Engine overhead: N trivial tasks through the DAG engine vs the same work as bare dask.delayed.

Both run on the same LocalCluster (2 worker processes, 1 thread each) in the same process; each
task writes one small JSON file. Prints one JSON line:
  overhead_ms_per_task = (engine_s - bare_s) / N * 1000 (median of repeats), ratio = engine_s / bare_s,
  resume_s = time to re-run the fully complete workflow (planning + store checks, no cluster).
Usage: python benchmarks/dag_overhead.py [--tasks 2000] [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import dask
    from distributed import Client, LocalCluster

    from pipeline.dag import RunOptions, load_workflow, run_workflow
    from trivial_stage import write_value

    bench_dir = str(Path(__file__).resolve().parent)
    os.environ["PYTHONPATH"] = os.pathsep.join([bench_dir, os.environ.get("PYTHONPATH", "")])
    engine, bare, resume = [], [], []
    with tempfile.TemporaryDirectory() as tmp, \
            LocalCluster(n_workers=args.workers, threads_per_worker=1, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        client.run(lambda d=bench_dir: sys.path.insert(0, d))
        for rep in range(args.repeats):
            wf_path = Path(tmp) / f"wf{rep}.toml"
            wf_path.write_text(f'[run]\nname = "bench"\nroot = "{tmp}/store{rep}"\nmodules = ["trivial_stage"]\n'
                               f'[stages.trivial]\ncount = {args.tasks}\n')
            wf = load_workflow(wf_path)
            t0 = time.perf_counter()
            report = run_workflow(wf, RunOptions(progress=False), client=client)
            engine.append(time.perf_counter() - t0)
            assert report["stages"]["trivial"]["ok"] == args.tasks, report["stages"]
            t0 = time.perf_counter()
            report = run_workflow(wf, RunOptions(progress=False))  # complete: no cluster is started
            resume.append(time.perf_counter() - t0)
            assert report["stages"]["trivial"]["cached"] == args.tasks

            folders = [Path(tmp) / f"bare{rep}" / f"t{i:05d}" for i in range(args.tasks)]
            for f in folders:
                f.mkdir(parents=True)
            t0 = time.perf_counter()
            tasks = [dask.delayed(write_value, pure=False)(str(f), i) for i, f in enumerate(folders)]
            client.compute(tasks, sync=True)
            bare.append(time.perf_counter() - t0)
    e, b = statistics.median(engine), statistics.median(bare)
    print(json.dumps({"benchmark": "dag_overhead", "tasks": args.tasks, "workers": args.workers,
                      "engine_s": round(e, 3), "bare_dask_delayed_s": round(b, 3),
                      "overhead_ms_per_task": round((e - b) / args.tasks * 1000, 3), "ratio": round(e / b, 2),
                      "resume_s": round(statistics.median(resume), 3), "repeats": args.repeats,
                      "baseline": "bare dask.delayed on the same LocalCluster"}))


if __name__ == "__main__":
    main()
