"""The parametric body: Anny (default topology, 13,718 vertices, Z up, metres) wrapped as a
batched, differentiable torch model with our shape / identity / pose spaces.

Modules (one job each): ``spaces`` (labels, joints, validation), ``limits`` (joint limits),
``anny_data`` (the only anny adapter: build/cache/extract), ``anny_model`` (``BodyModel``),
``lbs`` (kinematics and skinning math), ``skin_weights``, ``mesh`` (topology, closest points),
``slicing`` (plane sections), ``align`` (rigid alignment to the mean body), ``measure`` (girths
and lengths), ``poses`` (named and random poses), ``bvh`` +
``retarget`` (motion capture), ``preview`` (PNG renders).

Mesh facts: 13,718 vertices, 27,420 triangles in four closed components (skin 13,348 vertices,
tongue 226, two eyes 72 each; every edge shared by exactly two faces). The eyeballs poke through
the skin of the eye cavities, so inside/outside tests (winding numbers, SDF) want
``BodyModel.shell_faces``, the skin alone (26,692 triangles, one closed oriented surface).

``model.body`` imports torch lazily: ``spaces``, ``limits``, ``poses``, ``bvh``, ``retarget``,
``align``, ``measure``, ``slicing`` and ``preview`` are numpy-only.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from model.body.anny_model import BodyModel, BodyOutput

__all__ = ["BodyModel", "BodyOutput"]


def __getattr__(name: str):
    # Lazy: importing model.body.spaces (e.g. in a light test) must not import torch or anny.
    if name in __all__:
        from model.body import anny_model

        return getattr(anny_model, name)
    raise AttributeError(f"module 'model.body' has no attribute {name!r}")
