"""The background batch prefetcher: same items in the same order as the plain iterator, source
errors raised at the consumer, and a thread that stops when the stream is dropped."""
from __future__ import annotations

import threading
import time

import pytest
import torch

from model.train.prefetch import Prefetched


def _items(n: int):
    for i in range(n):
        yield {"x": torch.full((4,), float(i)), "i": torch.tensor(i)}


def test_prefetched_items_are_the_sources_in_order():
    got = [int(b["i"]) for b in Prefetched(_items(50), depth=3)]
    assert got == list(range(50))


def test_a_source_error_reaches_the_consumer():
    def failing():
        yield from _items(2)
        raise ValueError("shard 7 is corrupt")

    it = Prefetched(failing())
    assert [int(next(it)["i"]) for _ in range(2)] == [0, 1]
    with pytest.raises(ValueError, match="shard 7"):
        next(it)


def test_close_stops_the_thread_of_an_endless_stream():
    def endless():
        i = 0
        while True:
            yield {"i": torch.tensor(i)}
            i += 1

    before = threading.active_count()
    it = Prefetched(endless(), depth=2)
    assert int(next(it)["i"]) == 0
    it.close()
    deadline = time.monotonic() + 5
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() == before


@pytest.mark.gpu
def test_cuda_batches_are_the_host_batches():
    """On CUDA the trainer's batches come through the prefetcher in pinned memory: the same values."""
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    from model.train.config import IdentityStage
    from model.train.data import MemoryData
    from model.train.trainer import batches, host_batches

    g = torch.Generator().manual_seed(0)
    records = [{"points": torch.rand(300, 3, generator=g).numpy(), "sdf": torch.rand(300, generator=g).numpy(),
                "normals": torch.rand(300, 3, generator=g).numpy(), "object": k} for k in range(3)]
    data = MemoryData(["a", "b", "c"], [], {"identity": records})
    cfg = IdentityStage(batch_objects=2, points=64)
    host = host_batches(data.stage("identity", points={"points": 64}), "identity", cfg, seed=3)
    dev = batches(data.stage("identity", points={"points": 64}), "identity", cfg, torch.device("cuda"), seed=3)
    for _ in range(5):
        a, b = next(host), next(dev)
        assert all(torch.equal(a[k], b[k].cpu()) for k in a)
