"""Upper-body blocks: bodice panels (full front/back, or a half front for open jackets) and a
one-piece sleeve whose cap is solved to the armhole length; and the seams joining them.

Bodice coordinates: the neck point (top of the shoulder seam) at v = 0, centre line at u = 0,
the panel hanging down to v = -length. Edge-index dicts use "+"/"-" for the panel's +u/-u side.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ops import mirror_panel
from ..model import Panel
from .common import (BACK_ROT, FRONT_ROT, LIMB_WRAP, SLEEVE_ROT, TORSO_WRAP, Body, Outline, Stitches,
                     edge_len, placement, remap, solve_monotone, worn)


@dataclass(frozen=True)
class BodiceShape:
    """Half-widths and depths (metres) of a bodice outline, symmetric about u = 0."""

    hem_half: float
    chest_half: float
    underarm: float          # depth of the underarm point below the neck point
    shoulder_out: tuple      # (u, v) of the shoulder end of the shoulder seam (+u side)
    shoulder_in: tuple       # (u, v) of the neck end of the shoulder seam (+u side)
    length: float            # depth of the hem below the neck point
    neck_depth: float        # depth of the neckline's lowest point below shoulder_in's v
    neck_style: str = "crew"  # crew | scoop | v


def bodice_shape(body: Body, *, length: float, ease: float, neck_style: str, front: bool,
                 hem_girth: float | None = None, strap: tuple[float, float] | None = None,
                 armhole_drop: float = 0.0, neck_depth: float | None = None,
                 neck_scale: float = 1.0) -> BodiceShape:
    """Standard bodice measurements. `strap` = (centre u, width) makes a tank-top shoulder;
    `hem_girth` (ease included) sets the hem, e.g. to match a skirt's waist; `neck_scale` widens
    the neckline (see `fit_bodice`)."""
    chest_half = body.chest * (1 + ease) / 4
    if hem_girth is not None:
        hem_half = hem_girth / 4
    else:
        hem_half = max(body.chest, body.torso_girth(length)) * (1 + ease) / 4
    sx, drop = body.shoulder_x, body.shoulder_drop
    nw = body.neck_half * (1.25 if neck_style == "scoop" else 1.0) * neck_scale
    out, inner = (sx, -drop), (nw, 0.0)
    if strap is not None:
        c, w = strap
        slope = drop / max(sx - nw, 1e-3)
        out = (c + w / 2, -slope * (c + w / 2 - nw))
        inner = (c - w / 2, -slope * (c - w / 2 - nw))
    chest_half = max(chest_half, out[0] + 0.03)      # the armhole must curve outwards
    if neck_depth is None:
        neck_depth = {"crew": 1.1 * nw, "scoop": 2.2 * nw, "v": 2.6 * nw}[neck_style] if front else 0.025
    return BodiceShape(hem_half=max(hem_half, 0.5 * chest_half), chest_half=chest_half,
                       underarm=body.armhole_depth + armhole_drop, shoulder_out=out, shoulder_in=inner,
                       length=length, neck_depth=neck_depth, neck_style=neck_style if front else "crew")


def _armhole_controls(under, shoulder, reach):
    """Cubic armhole from the underarm (leaving inwards, horizontally) up to the shoulder end."""
    c1 = (under[0] - 0.55 * reach, under[1])
    c2 = (shoulder[0] - 0.1 * reach, shoulder[1] - 0.45 * (shoulder[1] - under[1]))
    return c1, c2


def bodice_panel(name: str, s: BodiceShape, pl, *, split_hem: bool = False,
                 half: bool = False, overlap: float = 0.0) -> tuple[Panel, dict]:
    """Full bodice outline (or, with `half`, the +u half up to u = -overlap with an open front
    edge). Returns the panel and its edge indices."""
    L, (ox, oy), (ix, iy) = s.length, s.shoulder_out, s.shoulder_in
    under = (s.chest_half, -s.underarm)
    reach = max(s.chest_half - ox, 0.02)
    idx: dict = {}
    x0 = -overlap if half else -s.hem_half
    o = Outline((x0, -L))
    if split_hem and not half:
        idx["hem"] = [o.line((0.0, -L), "hem"), o.line((s.hem_half, -L), "hem")]
    else:
        idx["hem"] = [o.line((s.hem_half, -L), "hem")]
    idx["side+"] = o.line(under, "side")
    idx["armhole+"] = o.cubic(*_armhole_controls(under, (ox, oy), reach), (ox, oy), "armhole")
    idx["shoulder+"] = o.line((ix, iy), "shoulder")
    nd, k = s.neck_depth, 4.0 / 3.0
    if half:
        tip = (-overlap, iy - nd)
        idx["collar"] = (o.line(tip, "collar") if s.neck_style == "v" else
                         o.quad((ix, iy - nd), tip, "collar"))
        idx["front"] = o.close_line("front_opening")
        return o.panel(name, pl, "body"), idx
    if s.neck_style == "v":
        idx["collar"] = [o.line((0.0, iy - nd), "collar"), o.line((-ix, iy), "collar")]
    else:
        idx["collar"] = [o.cubic((ix, iy - k * nd), (-ix, iy - k * nd), (-ix, iy), "collar")]
    idx["shoulder-"] = o.line((-ox, oy), "shoulder")
    c1, c2 = _armhole_controls(under, (ox, oy), reach)
    idx["armhole-"] = o.cubic((-c2[0], c2[1]), (-c1[0], c1[1]), (-under[0], under[1]), "armhole")
    idx["side-"] = o.close_line("side")
    return o.panel(name, pl, "body"), idx


def collar_length(panel: Panel, idx: dict) -> float:
    """Length (m) of a bodice panel's neckline edges."""
    e = idx["collar"]
    return sum(edge_len(panel, i) for i in (e if isinstance(e, list) else [e]))


def fit_bodice(body: Body, pl: tuple, *, neck_ease: float, sleeve_ease: float | None, split_hem: bool = False,
               **shape) -> tuple[Panel, dict, Panel, dict]:
    """Front and back bodices (placements pl = (front, back)) whose openings fit the body:

    - the neckline (front + back collar edges) is at least the worn neck-base girth x (1 +
      neck_ease): the neckline's width is widened until it is (its depth follows the style);
    - with sleeves (sleeve_ease given), the armhole (front + back armhole edges) is at least the
      worn arm-root girth x (1 + sleeve_ease): the armhole is deepened until it is.
    `shape` are bodice_shape's other keywords (length, ease, neck_style, ...)."""
    def build(scale: float, drop: float):
        kw = dict(shape, neck_scale=scale, armhole_drop=shape.get("armhole_drop", 0.0) + drop)
        f = bodice_panel("front", bodice_shape(body, front=True, **kw), pl[0], split_hem=split_hem)
        b = bodice_panel("back", bodice_shape(body, front=False, **kw), pl[1], split_hem=split_hem)
        return f, b

    def collar(scale: float) -> float:
        (f, fi), (b, bi) = build(scale, 0.0)
        return collar_length(f, fi) + collar_length(b, bi)

    scale = solve_monotone(collar, worn(body.neck_base) * (1 + neck_ease), 1.0, 2.5)
    drop = 0.0
    if sleeve_ease is not None:
        def armhole(d: float) -> float:
            (f, fi), (b, bi) = build(scale, d)
            return edge_len(f, fi["armhole+"]) + edge_len(b, bi["armhole-"])

        drop = solve_monotone(armhole, worn(body.arm_root) * (1 + sleeve_ease), 0.0, 0.15)
    (f, fi), (b, bi) = build(scale, drop)
    return f, fi, b, bi


def torso_placements(body: Body, anchor_drop: float = 0.0):
    """Flat placements of a front and a back torso panel, neck point at the neck base."""
    d = body.torso_depth
    front = placement("torso", "neck_base", FRONT_ROT, (0.0, -d, -anchor_drop), TORSO_WRAP)
    back = placement("torso", "neck_base", BACK_ROT, (0.0, d, -anchor_drop), TORSO_WRAP)
    return front, back


def sleeve_panels(body: Body, armhole_len: float, *, length: float, ease: float,
                  cuff_girth: float | None = None) -> tuple[Panel, dict, Panel, dict]:
    """Left and right one-piece sleeves. The cap (two halves meeting at the top, u = 0) is solved
    so each half is exactly `armhole_len` long; `length` runs from the cap top to the cuff (at
    least 5 cm below the cap).
    Returns (left, its edges, right, its edges) with edge keys cuff, under+, under-, cap_front,
    cap_back."""
    bw = min(max(body.bicep, worn(body.arm_root)) * (1 + ease) / 2, 0.85 * armhole_len)
    girth = cuff_girth if cuff_girth is not None else body.arm_girth(length)
    cw = min(max(girth * (1 + ease) / 2, 0.35 * bw), bw)

    def cap(ch: float) -> Panel:
        return _sleeve_outline(bw, cw, ch, length)[0]

    ch = solve_monotone(lambda h: edge_len(cap(h), 2), armhole_len, 0.01, 0.6 * length + 0.3)
    length = max(length, ch + 0.05)  # a cap sleeve still needs an underarm seam
    left, idx = _sleeve_outline(bw, cw, ch, length)
    d = body.bicep / (2 * np.pi) + 0.02
    left = Panel(name="sleeve_l", vertices=left.vertices, edges=left.edges, label="arm",
                 placement=placement("arm_l", "shoulder_l", SLEEVE_ROT, (d, 0.0, 0.05), LIMB_WRAP))
    right, m = mirror_panel(left, "sleeve_r")
    idx_l = {"cuff": idx[0], "under+": idx[1], "cap_back": idx[2], "cap_front": idx[3], "under-": idx[4]}
    idx_r = remap(idx_l, m)
    idx_r["under+"], idx_r["under-"] = idx_r["under-"], idx_r["under+"]
    return left, idx_l, right, idx_r


def _sleeve_outline(bw: float, cw: float, ch: float, length: float) -> tuple[Panel, list[int]]:
    """Sleeve outline: cuff, +u underarm seam, cap halves (+u first), -u underarm seam."""
    o = Outline((-cw, -length))
    e = [o.line((cw, -length), "cuff"), o.line((bw, -ch), "underarm")]
    e.append(o.cubic((0.62 * bw, -0.95 * ch), (0.3 * bw, 0.0), (0.0, 0.0), "armhole"))
    e.append(o.cubic((-0.3 * bw, 0.0), (-0.62 * bw, -0.95 * ch), (-bw, -ch), "armhole"))
    e.append(o.close_line("underarm"))
    return o.panel("sleeve", placement("arm_l", "shoulder_l", SLEEVE_ROT, (0, 0, 0), None), "arm"), e


def sew_bodice(st: Stitches, front: str, fi: dict, back: str, bi: dict) -> None:
    """Side and shoulder seams of full front/back bodices (the back's -u side is the body's left)."""
    st.add(front, fi["side+"], back, bi["side-"])
    st.add(front, fi["side-"], back, bi["side+"])
    st.add(front, fi["shoulder+"], back, bi["shoulder-"])
    st.add(front, fi["shoulder-"], back, bi["shoulder+"])


def sew_sleeves(st: Stitches, front: str, fi: dict, back: str, bi: dict, sl: dict, sr: dict,
                front_r: str | None = None, fri: dict | None = None) -> None:
    """Sleeve caps into the armholes and the underarm seams. For an open front pass the left
    front as (front, fi) and the right front as (front_r, fri), each with its own "armhole+"."""
    st.add(front, fi["armhole+"], "sleeve_l", sl["cap_front"])
    st.add(back, bi["armhole-"], "sleeve_l", sl["cap_back"])
    if front_r is None:
        st.add(front, fi["armhole-"], "sleeve_r", sr["cap_front"])
    else:
        st.add(front_r, fri["armhole+"], "sleeve_r", sr["cap_front"])
    st.add(back, bi["armhole+"], "sleeve_r", sr["cap_back"])
    for name, ix in (("sleeve_l", sl), ("sleeve_r", sr)):
        st.add(name, ix["under+"], name, ix["under-"])
