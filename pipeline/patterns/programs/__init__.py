"""Garment programs: made-to-measure sewing patterns from a design and a measurement dict.

`GARMENTS` maps each garment type to (design class, build function). Every design class is a
frozen kw_only dataclass whose fields document their range (`DesignCls.describe()`).
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

from ..model import Pattern
from .base import MEASUREMENT_KEYS, Design, check_measurements
from .combos import DressDesign, JumpsuitDesign, build_dress, build_jumpsuit
from .lower import ShortsDesign, SkirtDesign, TrousersDesign, build_shorts, build_skirt, build_trousers
from .upper import (JacketDesign, LongSleeveDesign, TankDesign, TShirtDesign, build_jacket, build_longsleeve,
                    build_tank, build_tshirt)

GARMENTS: dict[str, tuple[type[Design], Callable[[Any, Mapping[str, float]], Pattern]]] = {
    cls.garment_type: (cls, fn) for cls, fn in (
        (TShirtDesign, build_tshirt), (LongSleeveDesign, build_longsleeve), (TankDesign, build_tank),
        (TrousersDesign, build_trousers), (ShortsDesign, build_shorts), (SkirtDesign, build_skirt),
        (DressDesign, build_dress), (JumpsuitDesign, build_jumpsuit), (JacketDesign, build_jacket))}
GARMENT_TYPES = tuple(GARMENTS)


def design_from_dict(d: Mapping[str, Any]) -> Design:
    """A design from {"type": garment_type, field: value, ...}; missing fields take defaults.
    ValueError names an unknown type or field, or an out-of-range value."""
    d = dict(d)
    kind = d.pop("type", None)
    if kind not in GARMENTS:
        raise ValueError(f"unknown garment type {kind!r} (one of {list(GARMENTS)})")
    cls = GARMENTS[kind][0]
    known = set(cls.describe())
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{kind}: unknown design field(s) {unknown} (known: {sorted(known)})")
    return cls(**d)


def build_pattern(design: Design | Mapping[str, Any], measurements: Mapping[str, float]) -> Pattern:
    """The made-to-measure pattern of `design` (a Design or its dict) for a measurement dict in
    metres with keys height, chest, waist, hips, shoulder_width, arm_length, inseam, neck."""
    if not isinstance(design, Design):
        design = design_from_dict(design)
    return GARMENTS[design.garment_type][1](design, check_measurements(measurements))


__all__ = ["GARMENTS", "GARMENT_TYPES", "MEASUREMENT_KEYS", "Design", "build_pattern", "check_measurements",
           "design_from_dict"]
