"""One CPU thread for body evaluations whose bytes must not depend on the machine.

A parallel reduction sums in an order set by the thread count, so the body model's vertices
differ in their last bits (6e-8 m measured, one thread against two) with the worker's threads.
Cloth is chaotic: a T-shirt draped on those two bodies ended 2.4 cm apart. Every body that feeds
a stored result (the bodies, canon and fields stages, the simulator's bodies, the benchmarks'
bodies and box meshes) is evaluated under `one_torch_thread`, so a result is a function of its
key, not of how many threads its worker had. Training and fitting, whose results are not keyed
by bytes, keep their threads.
"""
from __future__ import annotations

from contextlib import contextmanager


@contextmanager
def one_torch_thread():
    """torch on one intra-op thread inside the block, the previous count restored after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)
