"""Failpoints: named places where a fault-injection test makes the process die as `kill -9`
would, at an exact moment (mid-write), instead of by timing.

    failpoint("checkpoint.replace")     # a no-op unless the environment asks for it

NABC_FAILPOINTS="checkpoint.replace=2,shards.file=1" makes the process SIGKILL itself the 2nd
time it reaches "checkpoint.replace" (counts are per process). Unset (always, outside tests),
a failpoint costs one dictionary lookup. The kill is real: no cleanup, no atexit, no flushing.
"""
from __future__ import annotations

import os
import signal

_ENV = "NABC_FAILPOINTS"
_seen: dict[str, int] = {}


def _armed() -> dict[str, int]:
    spec = os.environ.get(_ENV, "")
    out = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        name, _, count = item.partition("=")
        out[name] = int(count or 1)
    return out


def failpoint(name: str) -> None:
    """Die here (SIGKILL) if NABC_FAILPOINTS arms `name` and this is its armed occurrence."""
    if _ENV not in os.environ:
        return
    want = _armed().get(name)
    if want is None:
        return
    _seen[name] = _seen.get(name, 0) + 1
    if _seen[name] == want:
        os.kill(os.getpid(), signal.SIGKILL)
