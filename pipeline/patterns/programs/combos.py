"""One-piece garments: dress (bodice + skirt) and jumpsuit (bodice + trousers)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..model import Pattern
from .base import Design, check_measurements, choice, param
from .bottoms import skirt_panels, trouser_panels
from .common import Body, Stitches, edge_len
from .lower import SKIRT_STYLES
from .tops import fit_bodice, sew_bodice, sew_sleeves, sleeve_panels, torso_placements
from .upper import NECK_STYLES


@dataclass(frozen=True, kw_only=True)
class DressDesign(Design):
    """Dress: front/back bodice to the waist, a two-panel skirt, optional sleeves."""

    garment_type = "dress"
    skirt_style: str = choice("aline", SKIRT_STYLES, "skirt shape: pencil, aline or circle")
    skirt_length: float = param(0.5, 0.2, 0.95, "waist to hem, fraction of the waist height above the floor")
    flare: float = param(0.4, 0.0, 1.0, "A-line flare: 0 just clears the hips, 1 = half circle")
    fullness: float = param(0.75, 0.5, 1.0, "circle skirt fullness: 0.5 half circle, 1 full circle")
    ease: float = param(0.08, 0.02, 0.3, "fractional ease on chest and hip girths")
    waist_ease: float = param(0.05, 0.0, 0.15, "fractional ease on the waist girth")
    sleeves: bool = choice(True, (True, False), "with sleeves (else sleeveless armholes)")
    sleeve_length: float = param(0.3, 0.1, 1.0, "sleeve length, fraction of the arm length (if sleeves)")
    sleeve_ease: float = param(0.15, 0.05, 0.5, "fractional ease on the arm girths")
    neck_style: str = choice("scoop", NECK_STYLES, "neckline shape")
    neck_ease: float = param(0.05, 0.0, 0.5, "fractional ease of the neckline over the worn neck-base girth")


@dataclass(frozen=True, kw_only=True)
class JumpsuitDesign(Design):
    """Jumpsuit: front/back bodice to the waist sewn to four trouser panels, optional sleeves."""

    garment_type = "jumpsuit"
    leg_length: float = param(0.88, 0.2, 0.9, "leg length below the crotch, fraction of the inseam (at most "
                                              "0.9, as trousers: the hem clears the instep)")
    leg_width: float = param(0.8, 0.4, 1.3, "hem girth / leg girth at the crotch")
    ease: float = param(0.1, 0.02, 0.3, "fractional ease on chest, hip and leg girths")
    waist_ease: float = param(0.08, 0.0, 0.2, "fractional ease on the waist girth")
    sleeves: bool = choice(False, (True, False), "with sleeves (else sleeveless armholes)")
    sleeve_length: float = param(0.3, 0.1, 1.0, "sleeve length, fraction of the arm length (if sleeves)")
    sleeve_ease: float = param(0.15, 0.05, 0.5, "fractional ease on the arm girths")
    neck_style: str = choice("crew", NECK_STYLES, "neckline shape")
    neck_ease: float = param(0.05, 0.0, 0.5, "fractional ease of the neckline over the worn neck-base girth")


def _bodice(d, b: Body, hem_girth: float, split_hem: bool, st: Stitches):
    front, fi, back, bi = fit_bodice(b, torso_placements(b), neck_ease=d.neck_ease,
                                     sleeve_ease=d.sleeve_ease if d.sleeves else None, split_hem=split_hem,
                                     length=b.waist_depth, ease=d.ease, neck_style=d.neck_style, hem_girth=hem_girth)
    sew_bodice(st, "front", fi, "back", bi)
    panels = [front, back]
    if d.sleeves:
        sl, sli, sr, sri = sleeve_panels(b, edge_len(front, fi["armhole+"]),
                                         length=d.sleeve_length * b.arm_length, ease=d.sleeve_ease)
        sew_sleeves(st, "front", fi, "back", bi, sli, sri)
        panels += [sl, sr]
    return panels, fi, bi


def _pattern(d: Design, m, panels, st: Stitches) -> Pattern:
    return Pattern(name=d.garment_type, panels=tuple(panels), stitches=tuple(st.items),
                   garment_type=d.garment_type, design=d.to_dict(), measurements=dict(m))


def build_dress(d: DressDesign, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    st = Stitches()
    top, fi, bi = _bodice(d, b, b.waist * (1 + d.waist_ease), False, st)
    skirt, sst, wi = skirt_panels(b, style=d.skirt_style, length=d.skirt_length * b.waist_height, ease=d.ease,
                                  waist_ease=d.waist_ease, flare=d.flare, fullness=d.fullness,
                                  anchor_drop=b.waist_depth)
    st.items += sst.items
    st.add("front", fi["hem"][0], "skirt_front", wi["skirt_front"])
    st.add("back", bi["hem"][0], "skirt_back", wi["skirt_back"])
    return _pattern(d, m, top + skirt, st)


def build_jumpsuit(d: JumpsuitDesign, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    st = Stitches()
    top, fi, bi = _bodice(d, b, b.waist * (1 + d.waist_ease), True, st)
    legs, lst, wi = trouser_panels(b, leg_length=d.leg_length * b.inseam, hem_ratio=d.leg_width, ease=d.ease,
                                   waist_ease=d.waist_ease, back_rise=0.0)
    st.items += lst.items
    # hem halves left to right as seen from outside: the front's -u half is the body's right,
    # the back's -u half the body's left
    st.add("front", fi["hem"][0], "front_r", wi["front_r"])
    st.add("front", fi["hem"][1], "front_l", wi["front_l"])
    st.add("back", bi["hem"][0], "back_l", wi["back_l"])
    st.add("back", bi["hem"][1], "back_r", wi["back_r"])
    return _pattern(d, m, top + legs, st)
