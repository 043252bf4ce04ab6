"""Data-parallel training across processes (torchrun): who this process is, and the few
collectives the trainer needs.

    torchrun --standalone --nproc_per_node 4 --no-python nabc model train DATA OUT --device cuda

torchrun starts one process per GPU and sets RANK, WORLD_SIZE and LOCAL_RANK (plus the
rendezvous address); ``join`` initialises torch.distributed from them, once per process
(nccl on CUDA, gloo on the CPU), and places the process on GPU LOCAL_RANK.

Why an explicit gradient all-reduce rather than DistributedDataParallel: the trainer never
calls the model's forward (the loss terms call its sub-networks and code tables directly), a
stage trains a subset of the parameters while gradients flow through frozen ones, and the
latent code tables get dense gradients with zero rows for unseen objects. ``GradientAverager``
reduces exactly the parameters a stage trains, codes included, in one flat buffer per step, and
a parameter no rank used stays without a gradient, as in a single process (so Adam skips it,
and a world of one is bit-identical to no distribution at all). Unlike DDP it does not overlap
the all-reduce with the backward pass: the stage networks are small (a 5 x 512 SIREN's
gradients are ~5 MB, tens of microseconds over NVLink against milliseconds of compute).
"""
from __future__ import annotations

import atexit
import os
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Ranks:
    """This process's place in the run. world 1 and not active: a plain single process."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    active: bool = False  # a process group is initialised (collectives run, even for world 1)

    @property
    def main(self) -> bool:
        """Rank 0 writes checkpoints, curves, logs and shows the progress bar."""
        return self.rank == 0


SINGLE = Ranks()


def launched_by_torchrun() -> bool:
    """True when the torchrun environment (RANK and WORLD_SIZE) is present."""
    return "RANK" in os.environ and "WORLD_SIZE" in os.environ


def join(device: str | torch.device, enable: bool | None = None) -> tuple[Ranks, torch.device]:
    """Join the process group (initialising it from torchrun's environment if needed) and
    return (ranks, this process's device).

    enable: None = distributed when a process group exists or torchrun launched us; False =
    a single process whatever the environment; True = require a distributed launch.
    device: "cpu" or "cuda"; under a distributed launch "cuda" becomes cuda:LOCAL_RANK.
    """
    device = torch.device(device)
    if enable is False or (enable is None and not dist.is_initialized() and not launched_by_torchrun()):
        return SINGLE, device
    if not dist.is_available():
        raise RuntimeError("distributed training needs torch.distributed, which this torch build lacks")
    local = int(os.environ.get("LOCAL_RANK", dist.get_rank() if dist.is_initialized() else 0))
    if device.type == "cuda" and device.index is not None and device.index != local:
        raise ValueError(f"device {device} in a distributed launch: give --device cuda, and each process "
                         f"takes GPU LOCAL_RANK (this one: cuda:{local})")
    if not dist.is_initialized():
        if not launched_by_torchrun():
            raise RuntimeError("distributed training was requested but RANK/WORLD_SIZE are not set: "
                               "launch with `torchrun --nproc_per_node N ...`")
        # once per process: a second init after destroy_process_group fails intermittently (gloo)
        if device.type == "cuda":
            torch.cuda.set_device(local)  # NCCL binds each rank to its own device
            dist.init_process_group("nccl", device_id=torch.device("cuda", local))
        else:
            dist.init_process_group("gloo")
        atexit.register(_leave)
    if device.type == "cuda":
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)
    return Ranks(rank=dist.get_rank(), world=dist.get_world_size(), local_rank=local, active=True), device


def _leave() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def stream_seed(base: int, rank: int) -> int:
    """The seed of rank `rank`'s data stream: `base` itself on rank 0 (a single process draws
    what rank 0 draws), an independent stream from (base, rank) elsewhere."""
    if rank == 0:
        return base
    return int(np.random.SeedSequence([base, rank]).generate_state(1, np.uint32)[0])


def broadcast_model(module: torch.nn.Module, ranks: Ranks) -> None:
    """Copy rank 0's parameters and buffers to every rank (replicas start identical)."""
    if not ranks.active:
        return
    with torch.no_grad():
        for t in list(module.parameters()) + list(module.buffers()):
            dist.broadcast(t.data, src=0)


class GradientAverager:
    """Replaces each trained parameter's gradient by its mean over the ranks, in one all-reduce
    of a flat buffer per step.

    params: the same list, in the same order, on every rank. Which of them have a gradient is
    agreed once, at the first call (one collective read on the host); later calls never wait
    for the GPU on the host, so the next batch is prepared while this step still runs. A rank
    without a gradient for an agreed parameter contributes zeros; a parameter no rank had a
    gradient for at that first step is left alone (grad None, so Adam skips it, as in a single
    process). Which parameters get gradients is fixed by the stage's code, not by the data.
    """

    def __init__(self, params: list[torch.nn.Parameter], ranks: Ranks) -> None:
        self.params, self.ranks = params, ranks
        self.agreed: list[torch.nn.Parameter] | None = None

    def _agree(self) -> list[torch.nn.Parameter]:
        dev = self.params[0].device
        flags = torch.tensor([float(p.grad is not None) for p in self.params], device=dev)
        dist.all_reduce(flags, op=dist.ReduceOp.MAX)
        return [p for p, f in zip(self.params, flags.tolist()) if f > 0]

    def __call__(self) -> None:
        if not self.ranks.active:
            return
        if self.agreed is None:
            self.agreed = self._agree()
        if not self.agreed:
            return
        flat = torch.cat([p.grad.reshape(-1).float() if p.grad is not None
                          else torch.zeros(p.numel(), device=p.device) for p in self.agreed])
        dist.all_reduce(flat)
        flat /= self.ranks.world
        offset = 0
        for p in self.agreed:
            g = flat[offset:offset + p.numel()].view_as(p).to(p.dtype)
            if p.grad is None:
                p.grad = g.clone()
            else:
                p.grad.copy_(g)
            offset += p.numel()


def mean_over_ranks(values: list[float], ranks: Ranks) -> list[float]:
    """Mean of each value over the ranks (float64); the values themselves on a single process."""
    if not ranks.active:
        return values
    dev = torch.device("cuda", ranks.local_rank) if dist.get_backend() == "nccl" else torch.device("cpu")
    t = torch.tensor(values, dtype=torch.float64, device=dev)
    dist.all_reduce(t)
    return (t / ranks.world).tolist()


def barrier(ranks: Ranks) -> None:
    if ranks.active:
        dist.barrier()
