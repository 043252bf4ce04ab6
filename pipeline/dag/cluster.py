"""The LocalCluster of a run: CPU workers, plus one worker per GPU, each pinned to its GPU.

    ids = gpu_device_ids(None)                       # every GPU torch sees, e.g. ["0", "1"]
    with local_cluster(cpu_workers=16, gpu_ids=ids, threads=1) as cluster: ...

GPU worker k offers the resource `GPU=1` and runs with `CUDA_VISIBLE_DEVICES=ids[k]`, so it, and
every process it starts (stages with `isolate = True` run in a subprocess that inherits the
worker's environment), sees exactly one device, as `cuda:0`. Pinning by environment rather than
by a `cuda:k` device string is what keeps that true for code we do not control (warp, newton,
anny create their own contexts). CPU workers offer `blender` and get `CUDA_VISIBLE_DEVICES=""`
when the run has GPU workers: their tasks run with device "cpu" (see `runner`), and a stray
CUDA call there would otherwise put a context (~0.5 GB) on GPU 0 once per worker.

An external cluster (`--scheduler`) is the user's to pin: one `dask worker` per GPU, started as
`CUDA_VISIBLE_DEVICES=k dask worker ADDR --nworkers 1 --resources "GPU=1"`.
"""
from __future__ import annotations

import logging
import os
from typing import Any


class ClusterError(RuntimeError):
    """The requested workers cannot be made on this machine (the message says why and the fix)."""


def gpu_device_ids(count: int | None) -> list[str]:
    """CUDA_VISIBLE_DEVICES entries of `count` GPU workers, in order.

    count: GPU workers wanted; None means one per GPU torch sees. The ids are taken from this
    process's own CUDA_VISIBLE_DEVICES when it is set (so `CUDA_VISIBLE_DEVICES=2,3 nabc data run`
    gives workers "2" and "3"), else they are "0".."count-1". An explicit count needs no GPU
    (tests simulate GPU workers on a CPU machine this way).
    """
    parent = os.environ.get("CUDA_VISIBLE_DEVICES")
    listed = None if parent is None else [s.strip() for s in parent.split(",") if s.strip()]
    if count is None:
        import torch  # only to count devices, and only for a CUDA run

        count = torch.cuda.device_count()
        if count == 0:
            raise ClusterError("[run] device is cuda but torch sees no CUDA device "
                               f"(CUDA_VISIBLE_DEVICES={parent!r}); set [run] device = \"cpu\" "
                               "or run on a machine with a GPU")
    if count < 0:
        raise ClusterError(f"--gpus {count}: give 0 or more GPU workers")
    if listed is None:
        return [str(k) for k in range(count)]
    if count > len(listed):
        raise ClusterError(f"--gpus {count}, but CUDA_VISIBLE_DEVICES={parent!r} lists {len(listed)} "
                           "device(s); ask for fewer GPU workers or widen CUDA_VISIBLE_DEVICES")
    return listed[:count]


def tls_security(address: str, ca_file: str | None, cert: str | None, key: str | None) -> Any:
    """A distributed Security for a TLS scheduler address (tls://...), or None for a plain one.

    ca_file: the CA that signed the scheduler's certificate; cert / key: this client's
    certificate and private key (PEM; key may be None when the certificate file holds both).
    Without these flags a tls:// address still works when dask's own configuration
    (distributed.comm.tls.*) names the files. ClusterError names the flag to fix."""
    from pathlib import Path

    given = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    if not any(given.values()):
        return None
    if not address.startswith("tls://"):
        raise ClusterError(f"--scheduler {address}: TLS files were given but the address is not tls://...; use "
                           f"tls://HOST:PORT, or drop {', '.join(k for k, v in given.items() if v)}")
    if not ca_file or not cert:
        raise ClusterError("TLS to the scheduler needs --tls-ca-file (the CA) and --tls-cert (this client's "
                           "certificate; --tls-key if the key is a separate file)")
    for flag, value in given.items():
        if value and not Path(value).is_file():
            raise ClusterError(f"{flag} {value}: no such file")
    from distributed.security import Security

    return Security(tls_ca_file=ca_file, tls_client_cert=cert, tls_client_key=key, require_encryption=True)


def worker_specs(cpu_workers: int, gpu_ids: list[str], threads: int, memory_gib: float,
                 tasks_per_gpu: int = 1) -> dict[str, dict]:
    """SpecCluster worker specs: `cpu-<k>` workers and one `gpu-<k>` worker per entry of gpu_ids.

    Every worker gets an equal share of `memory_gib` (its memory limit and its MEMORY resource,
    GiB) and `threads` threads (the BLAS/OpenMP pools are sized to match: several worker
    processes with a full-size pool each would oversubscribe the cores). A GPU worker offers
    GPU=tasks_per_gpu with as many threads, so that many GPU tasks share its GPU at once (more
    than one overlaps a task's CPU phases, e.g. an isolated stage's start-up, with another's
    GPU work).
    """
    from distributed import Nanny

    total = cpu_workers + len(gpu_ids)
    if total < 1:
        raise ClusterError("no workers: give --workers >= 1, or GPU workers with [run] device = \"cuda\"")
    share = round(memory_gib / total, 2)
    pools = {name: str(threads) for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    base = {"nthreads": threads, "host": "127.0.0.1", "dashboard": False, "silence_logs": logging.ERROR,
            "memory_limit": f"{share:.2f}GiB"}
    specs: dict[str, dict[str, Any]] = {}
    for k in range(cpu_workers):
        env = dict(pools, **({"CUDA_VISIBLE_DEVICES": ""} if gpu_ids else {}))
        specs[f"cpu-{k}"] = {"cls": Nanny, "options": dict(base, resources={"blender": 1, "MEMORY": share}, env=env)}
    if tasks_per_gpu < 1:
        raise ClusterError(f"tasks_per_gpu {tasks_per_gpu}: give 1 or more")
    for k, dev in enumerate(gpu_ids):
        specs[f"gpu-{k}"] = {"cls": Nanny, "options": dict(
            base, nthreads=max(threads, tasks_per_gpu), resources={"GPU": tasks_per_gpu, "MEMORY": share},
            env=dict(pools, CUDA_VISIBLE_DEVICES=dev))}
    return specs


def local_cluster(cpu_workers: int, gpu_ids: list[str], threads: int = 1, tasks_per_gpu: int = 1,
                  dashboard_address: str = "127.0.0.1:0") -> Any:
    """A started SpecCluster on this machine (scheduler and workers listen on 127.0.0.1 only; the
    dashboard at `dashboard_address`, loopback by default, "" for none); other arguments as in
    `worker_specs`."""
    from distributed import Scheduler, SpecCluster

    memory_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    options = {"host": "127.0.0.1", "dashboard": bool(dashboard_address)}
    if dashboard_address:
        options["dashboard_address"] = dashboard_address
    scheduler = {"cls": Scheduler, "options": options}
    return SpecCluster(workers=worker_specs(cpu_workers, gpu_ids, threads, memory_gib, tasks_per_gpu),
                       scheduler=scheduler,
                       silence_logs=logging.ERROR, name="nabc")
