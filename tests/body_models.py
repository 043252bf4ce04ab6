"""The tests' body models, loaded once per process: Anny at float32 (as the stages evaluate it)
and at float64 (round-trip precision checks). The first load builds the Anny cache (~46 s,
<repo>/.cache/anny); later ones load it in ~2 s. The root conftest exposes them as the session
fixtures `body_model` and `body_model64`; module-level helpers call these directly."""
from __future__ import annotations

import functools


@functools.lru_cache(maxsize=1)
def float32():
    from pipeline.bodies.artifact import body_model

    return body_model()  # the product's own per-process instance (default cache, CPU)


@functools.lru_cache(maxsize=1)
def float64():
    import torch

    from model.body import BodyModel

    return BodyModel(dtype=torch.float64)
