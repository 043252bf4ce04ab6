"""Design dataclasses: every field documented with its range, validated on construction.

A design is a frozen, keyword-only dataclass whose fields are declared with `param` (a float in
[lo, hi]) or `choice` (one of a list, bools included). Each field's metadata keeps `doc` and
`range` or `choices`, so samplers and UIs can read them.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

MEASUREMENT_KEYS = ("height", "chest", "waist", "hips", "shoulder_width", "arm_length", "inseam", "neck")
# Optional, measured on our bodies (model.body.measure): the girths openings are drafted from, the
# waist's height and the crotch length (total rise) trousers are drafted from. A measurement dict
# from another tool may lack them; drafting then estimates them (programs.common).
OPTIONAL_MEASUREMENT_KEYS = ("neck_base", "arm_root", "waist_height", "crotch_length")
# The bounds catch wrong units (cm, mm), not rare people: Anny's extreme adults reach them (height
# phenotype 0.9, weight 0.9: 2.34 m tall, a 1.19 m inseam).
_PLAUSIBLE = {"height": (0.9, 2.6), "chest": (0.5, 1.8), "waist": (0.4, 1.8), "hips": (0.5, 1.8),
              "shoulder_width": (0.2, 0.7), "arm_length": (0.3, 0.9), "inseam": (0.4, 1.3), "neck": (0.2, 0.6),
              "neck_base": (0.2, 0.8), "arm_root": (0.12, 0.8), "waist_height": (0.5, 1.7),
              "crotch_length": (0.3, 1.3)}


def param(default: float, lo: float, hi: float, doc: str):
    """A float design field in [lo, hi]."""
    return field(default=default, metadata={"doc": doc, "range": (lo, hi)})


def choice(default: Any, options, doc: str):
    """A design field taking one of `options` (strings or bools)."""
    return field(default=default, metadata={"doc": doc, "choices": tuple(options)})


@dataclass(frozen=True, kw_only=True)
class Design:
    """Base of all garment designs; `garment_type` names the program that builds it."""

    garment_type: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v, md = getattr(self, f.name), f.metadata
            if "range" in md:
                lo, hi = md["range"]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
                    raise ValueError(f"{self.garment_type}.{f.name} = {v!r} is outside [{lo}, {hi}]: {md['doc']}")
                object.__setattr__(self, f.name, float(v))
            elif "choices" in md and v not in md["choices"]:
                raise ValueError(f"{self.garment_type}.{f.name} = {v!r} is not one of {list(md['choices'])}")

    def to_dict(self) -> dict[str, Any]:
        """{"type": garment_type, field: value, ...} (JSON-ready)."""
        return {"type": self.garment_type, **dataclasses.asdict(self)}

    @classmethod
    def describe(cls) -> dict[str, dict[str, Any]]:
        """Field name -> {"doc", "default", "range" | "choices"}."""
        out = {}
        for f in dataclasses.fields(cls):
            out[f.name] = {"default": f.default, **{k: v for k, v in f.metadata.items()}}
        return out


def check_measurements(m: Mapping[str, float]) -> dict[str, float]:
    """The eight body measurements (metres) as floats, plus the optional ones present (NaN counts
    as absent); ValueError names a missing/implausible one."""
    missing = [k for k in MEASUREMENT_KEYS if k not in m]
    if missing:
        raise ValueError(f"measurement {missing[0]!r} is missing (need {list(MEASUREMENT_KEYS)})")
    optional = [k for k in OPTIONAL_MEASUREMENT_KEYS if m.get(k) is not None and np.isfinite(float(m[k]))]
    out = {}
    for k in MEASUREMENT_KEYS + tuple(optional):
        v = float(m[k])
        lo, hi = _PLAUSIBLE[k]
        if not (lo <= v <= hi):
            raise ValueError(f"measurement {k!r} = {v} m is implausible (expected {lo}-{hi} m; "
                             "metres, girths as circumferences)")
        out[k] = v
    return out
