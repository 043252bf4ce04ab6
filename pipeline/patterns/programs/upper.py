"""Tops: T-shirt, long-sleeve shirt, tank top, open-front jacket/coat."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..model import Pattern
from ..ops import mirror_panel
from .base import Design, check_measurements, choice, param
from .common import EY, EZ, LIMB_WRAP, Body, Stitches, band_panel, basis_rotvec, edge_len, placement, remap
from .tops import bodice_panel, bodice_shape, fit_bodice, sew_bodice, sew_sleeves, sleeve_panels, torso_placements

NECK_STYLES = ("crew", "scoop", "v")
CUFF_ROT = basis_rotvec(-EY, -EZ)  # a cuff strip seen from outside, extending towards the hand


@dataclass(frozen=True, kw_only=True)
class TShirtDesign(Design):
    """Short-sleeved T-shirt: front, back, two one-piece sleeves."""

    garment_type = "tshirt"
    sleeve_length: float = param(0.3, 0.1, 0.6, "sleeve length from the shoulder point, fraction of the arm length")
    body_length: float = param(0.37, 0.3, 0.5, "neck point to hem, fraction of body height")
    ease: float = param(0.12, 0.02, 0.35, "fractional ease on chest and hip girths (0.1 = 10% looser)")
    sleeve_ease: float = param(0.15, 0.05, 0.5, "fractional ease on the arm girths")
    neck_style: str = choice("crew", NECK_STYLES, "neckline shape: crew (round), scoop (wide, deep) or v")
    neck_ease: float = param(0.05, 0.0, 0.5, "fractional ease of the neckline over the worn neck-base girth")


@dataclass(frozen=True, kw_only=True)
class LongSleeveDesign(Design):
    """Long-sleeved shirt: front, back, sleeves and optional cuffs."""

    garment_type = "longsleeve"
    sleeve_length: float = param(0.92, 0.75, 1.05, "sleeve length (cuff included), fraction of the arm length")
    body_length: float = param(0.42, 0.3, 0.5, "neck point to hem, fraction of body height")
    ease: float = param(0.12, 0.02, 0.35, "fractional ease on chest and hip girths")
    sleeve_ease: float = param(0.2, 0.05, 0.5, "fractional ease on the arm girths")
    neck_style: str = choice("crew", NECK_STYLES, "neckline shape")
    neck_ease: float = param(0.05, 0.0, 0.5, "fractional ease of the neckline over the worn neck-base girth")
    cuffs: bool = choice(True, (True, False), "add a cuff strip at each sleeve end")
    cuff_height: float = param(0.05, 0.02, 0.1, "cuff strip height (m), used when cuffs is true")


@dataclass(frozen=True, kw_only=True)
class TankDesign(Design):
    """Sleeveless tank top with shoulder straps: front and back."""

    garment_type = "tank"
    body_length: float = param(0.38, 0.28, 0.5, "neck point to hem, fraction of body height")
    ease: float = param(0.08, 0.0, 0.3, "fractional ease on chest and hip girths")
    strap_width: float = param(0.04, 0.02, 0.1, "shoulder strap width (m)")
    strap_position: float = param(0.65, 0.45, 0.9, "strap centre, fraction of half the shoulder width")
    armhole_drop: float = param(0.04, 0.0, 0.1, "extra armhole depth below the usual underarm (m)")
    neck_depth: float = param(0.12, 0.05, 0.3, "front neckline depth below the strap (m)")


@dataclass(frozen=True, kw_only=True)
class JacketDesign(Design):
    """Open-front jacket or coat: two fronts, a back, long sleeves."""

    garment_type = "jacket"
    length: float = param(0.42, 0.35, 0.65, "neck point to hem, fraction of body height (hip to knee)")
    ease: float = param(0.2, 0.1, 0.45, "fractional ease on chest and hip girths")
    sleeve_length: float = param(0.97, 0.8, 1.05, "sleeve length, fraction of the arm length")
    sleeve_ease: float = param(0.3, 0.15, 0.6, "fractional ease on the arm girths")
    opening_depth: float = param(0.6, 0.2, 1.0, "depth of the V opening, fraction of the neck-to-waist length")
    front_gap: float = param(0.02, 0.0, 0.1, "gap between the two fronts at the centre (m)")


def _tee_like(name, d, m, *, sleeve_length: float | None, cuff_girth=None) -> tuple[list, Stitches, dict, Body]:
    b = Body(check_measurements(m))
    L = d.body_length * b.height
    front, fi, back, bi = fit_bodice(b, torso_placements(b), neck_ease=d.neck_ease,
                                     sleeve_ease=None if sleeve_length is None else d.sleeve_ease,
                                     length=L, ease=d.ease, neck_style=d.neck_style)
    st = Stitches()
    sew_bodice(st, "front", fi, "back", bi)
    panels = [front, back]
    sleeves = {}
    if sleeve_length is not None:
        sl, sli, sr, sri = sleeve_panels(b, edge_len(front, fi["armhole+"]), length=sleeve_length,
                                         ease=d.sleeve_ease, cuff_girth=cuff_girth)
        sew_sleeves(st, "front", fi, "back", bi, sli, sri)
        panels += [sl, sr]
        sleeves = {"sleeve_l": (sl, sli), "sleeve_r": (sr, sri)}
    return panels, st, sleeves, b


def _pattern(d: Design, m, panels, st: Stitches) -> Pattern:
    return Pattern(name=d.garment_type, panels=tuple(panels), stitches=tuple(st.items),
                   garment_type=d.garment_type, design=d.to_dict(), measurements=dict(m))


def build_tshirt(d: TShirtDesign, m: Mapping[str, float]) -> Pattern:
    panels, st, _, _ = _tee_like("tshirt", d, m, sleeve_length=d.sleeve_length * m["arm_length"])
    return _pattern(d, m, panels, st)


def build_longsleeve(d: LongSleeveDesign, m: Mapping[str, float]) -> Pattern:
    total = d.sleeve_length * m["arm_length"]
    length = total - (d.cuff_height if d.cuffs else 0.0)
    b0 = Body(check_measurements(m))
    panels, st, sleeves, b = _tee_like("longsleeve", d, m, sleeve_length=length,
                                       cuff_girth=1.3 * b0.wrist / (1 + d.sleeve_ease))
    if d.cuffs:
        sl, sli = sleeves["sleeve_l"]
        cuff_len = edge_len(sl, sli["cuff"])
        pl = placement("arm_l", "wrist_l", CUFF_ROT, (b.bicep / (2 * np.pi), 0.0, b.arm_length - length + 0.05), LIMB_WRAP)
        cl, ci = band_panel("cuff_l", [cuff_len], d.cuff_height, pl, label="cuff")
        cr, m_idx = mirror_panel(cl, "cuff_r")
        for cuff, idx, sleeve in ((cl, ci, "sleeve_l"), (cr, remap(ci, m_idx), "sleeve_r")):
            st.add(sleeve, sleeves[sleeve][1]["cuff"], cuff.name, idx["bottom"][0])
            st.add(cuff.name, idx["side+"], cuff.name, idx["side-"])
        panels += [cl, cr]
    return _pattern(d, m, panels, st)


def build_tank(d: TankDesign, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    L = d.body_length * b.height
    strap = (d.strap_position * b.shoulder_x, d.strap_width)
    fpl, bpl = torso_placements(b)
    kw = dict(length=L, ease=d.ease, neck_style="scoop", strap=strap, armhole_drop=d.armhole_drop)
    front, fi = bodice_panel("front", bodice_shape(b, front=True, neck_depth=d.neck_depth, **kw), fpl)
    back, bi = bodice_panel("back", bodice_shape(b, front=False, neck_depth=0.5 * d.neck_depth, **kw), bpl)
    st = Stitches()
    sew_bodice(st, "front", fi, "back", bi)
    return _pattern(d, m, [front, back], st)


def build_jacket(d: JacketDesign, m: Mapping[str, float]) -> Pattern:
    b = Body(check_measurements(m))
    L = d.length * b.height
    fpl, bpl = torso_placements(b)
    depth = d.opening_depth * b.waist_depth
    fs = bodice_shape(b, length=L, ease=d.ease, neck_style="v", front=True, neck_depth=depth)
    front_l, fli = bodice_panel("front_l", fs, fpl, half=True, overlap=-d.front_gap / 2)
    front_r, mi = mirror_panel(front_l, "front_r")
    fri = remap(fli, mi)
    back, bi = bodice_panel("back", bodice_shape(b, length=L, ease=d.ease, neck_style="crew", front=False), bpl)
    st = Stitches()
    st.add("front_l", fli["side+"], "back", bi["side-"])
    st.add("front_r", fri["side+"], "back", bi["side+"])
    st.add("front_l", fli["shoulder+"], "back", bi["shoulder-"])
    st.add("front_r", fri["shoulder+"], "back", bi["shoulder+"])
    sl, sli, sr, sri = sleeve_panels(b, edge_len(front_l, fli["armhole+"]), length=d.sleeve_length * b.arm_length,
                                     ease=d.sleeve_ease)
    sew_sleeves(st, "front_l", fli, "back", bi, sli, sri, front_r="front_r", fri=fri)
    return _pattern(d, m, [front_l, front_r, back, sl, sr], st)
