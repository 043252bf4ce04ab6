"""Draw garment designs from a workflow block with an explicit numpy Generator.

Block (a mapping, e.g. a TOML table):
    types   = ["tshirt", "skirt"]        # or "all"; garment types to draw from
    count   = 4                          # number of designs
    weights = [0.7, 0.3]                 # optional, per type
    [params]                             # optional overrides, per field or per type.field:
    ease = [0.05, 0.1]                   #   a [lo, hi] range inside the field's own range,
    "skirt.style" = ["pencil", "aline"]  #   a list of allowed choices,
    "tshirt.neck_style" = "v"            #   or one fixed value.
"ranges" and "choices" tables are accepted as aliases of "params". Unlisted fields are drawn
uniformly from their documented range or choices.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from .programs import GARMENTS, Design

BLOCK_KEYS = {"types", "count", "weights", "balanced", "params", "ranges", "choices"}


def _overrides(block: Mapping[str, Any], types: list[str]) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for key in ("params", "ranges", "choices"):
        params.update(dict(block.get(key) or {}))
    for key, value in params.items():
        kind, _, name = key.rpartition(".")
        owners = [kind] if kind else types
        if kind and kind not in types:
            raise ValueError(f"design block: parameter {key!r} names type {kind!r}, not among {types}")
        fields = [GARMENTS[t][0].describe().get(name) for t in owners]
        if not any(fields):
            raise ValueError(f"design block: no selected garment type has a parameter {name!r}")
        for t, f in zip(owners, fields):
            if f is not None:
                _check_override(f"{t}.{name}", f, value)
    return params


def _check_override(where: str, f: Mapping[str, Any], value) -> None:
    if "range" in f:
        lo, hi = f["range"]
        vals = value if isinstance(value, (list, tuple)) else [value]
        if isinstance(value, (list, tuple)) and (len(value) != 2 or value[0] > value[1]):
            raise ValueError(f"design block: {where} range must be [lo, hi], got {value!r}")
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi) for v in vals):
            raise ValueError(f"design block: {where} = {value!r} is outside the field's range [{lo}, {hi}]")
    else:
        vals = value if isinstance(value, (list, tuple)) else [value]
        bad = [v for v in vals if v not in f["choices"]]
        if bad or not vals:
            raise ValueError(f"design block: {where} choices {bad or value!r} not among {list(f['choices'])}")


def sample_design(garment_type: str, rng: np.random.Generator, params: Mapping[str, Any] | None = None) -> Design:
    """One design of `garment_type`, every field drawn from its range/choices or `params`."""
    cls = GARMENTS[garment_type][0]
    params = params or {}
    values = {}
    for f in dataclasses.fields(cls):
        spec = params.get(f"{garment_type}.{f.name}", params.get(f.name))
        md = f.metadata
        if "range" in md:
            lo, hi = spec if isinstance(spec, (list, tuple)) else (md["range"] if spec is None else (spec, spec))
            values[f.name] = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        else:
            options = list(spec) if isinstance(spec, (list, tuple)) else (list(md["choices"]) if spec is None else [spec])
            values[f.name] = options[int(rng.integers(len(options)))]
    return cls(**values)


def sample_designs(block: Mapping[str, Any], rng: np.random.Generator) -> list[Design]:
    """`block["count"]` designs drawn from the block's types and parameter overrides."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError("sample_designs needs an explicit numpy.random.Generator")
    unknown = sorted(set(block) - BLOCK_KEYS)
    if unknown:
        raise ValueError(f"design block: unknown key(s) {unknown} (known: {sorted(BLOCK_KEYS)})")
    types = block.get("types", "all")
    types = list(GARMENTS) if types == "all" else list(types)
    bad = [t for t in types if t not in GARMENTS]
    if bad or not types:
        raise ValueError(f"design block: unknown garment type(s) {bad} (known: {list(GARMENTS)})")
    count = block.get("count", 1)
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise ValueError(f"design block: count must be a non-negative integer, got {count!r}")
    weights = block.get("weights")
    if weights is not None:
        w = np.asarray(weights, float)
        if w.shape != (len(types),) or (w < 0).any() or w.sum() <= 0:
            raise ValueError(f"design block: weights must be {len(types)} non-negative numbers, got {weights!r}")
        weights = w / w.sum()
    params = _overrides(block, types)
    if block.get("balanced", False):
        if weights is not None:
            raise ValueError("design block: give weights or balanced, not both")
        # every type count // len(types) times (the first count % len(types) types once more), in a
        # seeded order: a dataset with a guaranteed number of designs of each type
        picks = rng.permutation(np.arange(count) % len(types))
    else:
        picks = rng.choice(len(types), size=count, p=weights)
    return [sample_design(types[int(k)], rng, params) for k in picks]
