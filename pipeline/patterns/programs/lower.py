"""Bottoms: trousers, shorts, skirt (pencil, A-line, circle)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..model import Pattern
from .base import Design, check_measurements, choice, param
from .bottoms import skirt_panels, trouser_panels, waist_lengths, waistband
from .common import Body, Stitches

SKIRT_STYLES = ("pencil", "aline", "circle")


@dataclass(frozen=True, kw_only=True)
class TrousersDesign(Design):
    """Full-length trousers: four leg panels and an optional waistband."""

    garment_type = "trousers"
    # At most 0.9: a longer leg rests on the instep, where its break fold pooled into 0.08-0.13
    # intersecting pairs per triangle (cloth self-contact is off on the first attempt).
    length: float = param(0.88, 0.6, 0.9, "leg length below the crotch, fraction of the inseam (0.9: the hem "
                                          "just clears the instep)")
    leg_width: float = param(0.75, 0.4, 1.3, "hem girth / leg girth at the crotch (<1 tapered, >1 flared); "
                                            "never narrower than the body at the hem")
    ease: float = param(0.08, 0.02, 0.3, "fractional ease on hip and leg girths")
    waist_ease: float = param(0.03, 0.0, 0.1, "fractional ease on the waist girth")
    waistband: bool = choice(True, (True, False), "add a front and back waistband")
    band_height: float = param(0.04, 0.02, 0.08, "waistband height (m)")


@dataclass(frozen=True, kw_only=True)
class ShortsDesign(Design):
    """Shorts: four leg panels and an optional waistband."""

    garment_type = "shorts"
    length: float = param(0.2, 0.05, 0.45, "leg length below the crotch, fraction of the inseam")
    leg_width: float = param(1.0, 0.8, 1.4, "hem girth / leg girth at the crotch")
    ease: float = param(0.1, 0.02, 0.3, "fractional ease on hip and leg girths")
    waist_ease: float = param(0.03, 0.0, 0.1, "fractional ease on the waist girth")
    waistband: bool = choice(True, (True, False), "add a front and back waistband")
    band_height: float = param(0.04, 0.02, 0.08, "waistband height (m)")


@dataclass(frozen=True, kw_only=True)
class SkirtDesign(Design):
    """Skirt of two panels (front, back) and an optional waistband."""

    garment_type = "skirt"
    style: str = choice("aline", SKIRT_STYLES, "pencil (straight), aline (flared sector) or circle")
    length: float = param(0.45, 0.2, 0.95, "waist to hem, fraction of the waist height above the floor")
    ease: float = param(0.06, 0.02, 0.25, "fractional ease on the hip girth")
    waist_ease: float = param(0.03, 0.0, 0.1, "fractional ease on the waist girth")
    flare: float = param(0.5, 0.0, 1.0, "A-line flare: 0 just clears the hips, 1 = a half-circle skirt")
    fullness: float = param(0.75, 0.5, 1.0, "circle skirt fullness: 0.5 half circle, 1 full circle")
    waistband: bool = choice(False, (True, False), "add a front and back waistband")
    band_height: float = param(0.04, 0.02, 0.08, "waistband height (m)")


def _with_band(d, body: Body, panels, st: Stitches, waist_idx: dict, front: list[str], back: list[str]):
    """Add a waistband sewn to the garment's waist edges (front/back panel names left to right)."""
    bands, bi = waistband(body, waist_lengths(panels, waist_idx, front), waist_lengths(panels, waist_idx, back),
                          d.band_height, st)
    for band, names in (("band_front", front), ("band_back", back)):
        for k, name in enumerate(names):
            st.add(band, bi[band]["bottom"][k], name, waist_idx[name])
    return panels + bands


def _pattern(d: Design, m, panels, st: Stitches) -> Pattern:
    return Pattern(name=d.garment_type, panels=tuple(panels), stitches=tuple(st.items),
                   garment_type=d.garment_type, design=d.to_dict(), measurements=dict(m))


def _legs(d, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    panels, st, wi = trouser_panels(b, leg_length=d.length * b.inseam, hem_ratio=d.leg_width,
                                    ease=d.ease, waist_ease=d.waist_ease)
    if d.waistband:
        # seen from outside: the front band runs from the body's right to its left, the back band the other way
        panels = _with_band(d, b, panels, st, wi, ["front_r", "front_l"], ["back_l", "back_r"])
    return _pattern(d, m, panels, st)


def build_trousers(d: TrousersDesign, m: Mapping[str, float]) -> Pattern:
    return _legs(d, m)


def build_shorts(d: ShortsDesign, m: Mapping[str, float]) -> Pattern:
    return _legs(d, m)


def build_skirt(d: SkirtDesign, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    panels, st, wi = skirt_panels(b, style=d.style, length=d.length * b.waist_height, ease=d.ease,
                                  waist_ease=d.waist_ease, flare=d.flare, fullness=d.fullness)
    if d.waistband:
        panels = _with_band(d, b, panels, st, wi, ["skirt_front"], ["skirt_back"])
    return _pattern(d, m, panels, st)
