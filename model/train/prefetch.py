"""Host batches made ahead on a background thread, so that reading, drawing and collating the
next batches overlaps the device's step instead of following it.

Measured on the demo shards (`benchmarks/train.py --dataset`): a batch of 8 objects x 16,384
points takes 5-20 ms of host work on the H200 machine's CPU (identity 20 ms, skinning 15 ms), as
long as or longer than a compiled default-network step there (4-20 ms); without overlap the card
waits for the host every step. The iterator is consumed by the one thread in order, so the
batches and their order are those of the plain iterator (a result stays a function of its key).
"""
from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import Any

import torch

_DONE = object()


class _Failure:
    def __init__(self, error: BaseException) -> None:
        self.error = error


class Prefetched:
    """Iterate `source` (dicts of tensors) `depth` items ahead on a daemon thread; with `pin`,
    tensors are copied to page-locked memory there, so the consumer's
    ``.to("cuda", non_blocking=True)`` is an asynchronous copy. An exception in the source is
    raised at the consumer's next ``next``. ``close`` (or dropping the object) stops the thread."""

    def __init__(self, source: Iterator[dict[str, torch.Tensor]], depth: int = 2, pin: bool = False) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, depth))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._fill, args=(source, pin), daemon=True,
                                        name="batch-prefetch")
        self._thread.start()

    def _put(self, item: Any) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _fill(self, source: Iterator, pin: bool) -> None:
        try:
            for item in source:
                if pin:
                    item = {k: v.pin_memory() if isinstance(v, torch.Tensor) else v for k, v in item.items()}
                if not self._put(item):
                    return
            self._put(_DONE)
        except BaseException as error:  # noqa: BLE001  (handed to the consumer, which raises it)
            self._put(_Failure(error))

    def __iter__(self) -> Prefetched:
        return self

    def __next__(self) -> dict[str, torch.Tensor]:
        item = self._queue.get()
        if item is _DONE:
            self._queue.put(_DONE)  # later calls stop too
            raise StopIteration
        if isinstance(item, _Failure):
            raise item.error
        return item

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def __del__(self) -> None:
        self._stop.set()
