"""Lower-body blocks: trouser legs (four panels), skirts (pencil with hip curve; A-line and
circle as annular sectors), and waistbands.

Coordinates: the waist line at v = 0, the garment hanging down. Trouser panels put the leg's
crease line at u = 0 so the box mesh can wrap them around the leg axis.
"""
from __future__ import annotations

import numpy as np

from .. import curves
from ..model import Edge, Panel, Wrap
from ..ops import mirror_panel
from .common import (BACK_ROT, CLOTH_OFFSET, FRONT_ROT, HIP_WRAP, Body, Outline, Stitches, band_panel, edge_len,
                     leg_wrap, placement, remap, solve_monotone)


def trouser_panels(body: Body, *, leg_length: float, hem_ratio: float, ease: float, waist_ease: float,
                   back_rise: float = 0.03) -> tuple[list[Panel], Stitches, dict]:
    """front_l, front_r, back_l, back_r with side, inseam and crotch seams sewn.

    leg_length: inseam-side length below the crotch (m); hem_ratio: hem girth / leg girth at the
    crotch. Returns (panels, stitches, waist edge index per panel)."""
    a = body.hips * (1 + ease) / 8                       # half of a quarter hip: crease in the middle
    wf = body.waist * (1 + waist_ease)
    hip_d = min(body.hip_depth, 0.8 * body.crotch_depth)
    ce_front, ce_back = _crotch_extensions(body)
    leg_girth = 4 * a + ce_front + ce_back
    hw = max(hem_ratio * leg_girth / 4, 0.25 * body.leg_girth(leg_length) * (1 + ease), 0.06)
    hem_depth = body.crotch_depth + leg_length         # the hem's drop below the waist: the leg sets it
    c = _crotch_depths(body, a, ce_front, ce_back, hem_depth, back_rise)
    panels, idx = {}, {}
    # the back's inner hem corner sits farther out by its longer extension, so both inseams run the
    # same width (and have one length) from crotch points at one depth: the back leg is the wider
    for name, rise, ce, inner in (("front_l", 0.0, c["ce_front"], hw),
                                  ("back_r", back_rise, c["ce_back"], hw + c["ce_back"] - c["ce_front"])):
        panels[name], idx[name] = _trouser_outline(name, a, wf / 4, ce, c["depth"], hip_d, -hem_depth, (inner, hw),
                                                   rise, body)
    panels["front_r"], m = mirror_panel(panels["front_l"], "front_r")
    idx["front_r"] = remap(idx["front_l"], m)
    panels["back_l"], m = mirror_panel(panels["back_r"], "back_l")
    idx["back_l"] = remap(idx["back_r"], m)
    st = Stitches()
    for side in ("l", "r"):
        f, b = f"front_{side}", f"back_{side}"
        for seam in ("side_lo", "side_up", "inseam"):
            st.add(f, idx[f][seam], b, idx[b][seam])
    st.add("front_l", idx["front_l"]["crotch"], "front_r", idx["front_r"]["crotch"])
    st.add("back_l", idx["back_l"]["crotch"], "back_r", idx["back_r"]["crotch"])
    order = ["front_l", "front_r", "back_l", "back_r"]
    return [panels[n] for n in order], st, {n: idx[n]["waist"] for n in order}


def _crotch_curve(a, ce, cd, rise) -> tuple[tuple, Edge]:
    """(start point, edge) of a front_l-layout crotch seam: from the waist at (-a, rise) straight
    down, then curving out to the crotch point (-a - ce, -cd)."""
    return (-a, rise), Edge("cubic", ((-a, -0.55 * cd), (-a - 0.45 * ce, -cd)), "crotch")


def _crotch_length(a, ce, cd, rise) -> float:
    p0, e = _crotch_curve(a, ce, cd, rise)
    return curves.edge_length(p0, (-a - ce, -cd), e)


def _crotch_extensions(body: Body) -> tuple[float, float]:
    """(front, back) crotch extensions (m), the pattern-making rule GarmentCode follows: together
    the thigh girth minus half the hips plus 5 cm of ease (what the leg ring needs beyond the four
    hip quarters), the front's share a sixteenth of the hips, the back the rest."""
    total = max(body.thigh - body.hips / 2 + 0.05, 0.06)
    front = min(body.hips / 16, 0.4 * total)
    return front, total - front


MIN_INSEAM = 0.05  # m: the shortest inseam a deeper crotch may leave (shorts)


def _crotch_depths(body: Body, a, ce_front, ce_back, hem_depth, back_rise) -> dict[str, float]:
    """The crotch of a trouser draft: {"depth"} (m) of the crotch points below the waist and
    {"ce_front", "ce_back"} extensions (m). The front and back crotch seams together must be the
    body's measured crotch length plus half a turn at the cloth's offset (they pass under the body
    7 mm off the skin). That length is reached by deepening the crotch from the measured
    waist-to-crotch drop plus 1.5 cm (`Body.crotch_depth`; the hem stays where the leg length puts
    it), as pattern makers do (the flat rise covers the belly's and the seat's curve); only where
    the inseam would get shorter than MIN_INSEAM (shorts, rompers) are the extensions widened, and
    only where the shallowest crotch is already too long (a short rise) are they narrowed. Why:
    solving only the extension for that length (the former draft) gave 19 cm flaps per panel on a
    short body, legs 1.7x the thigh that ballooned, stretched 25 cm below the feet and tangled at
    the crotch. Without a measured crotch length the depth is the drop."""
    def total(cd: float, scale: float = 1.0) -> float:
        return _crotch_length(a, ce_front * scale, cd, 0.0) + _crotch_length(a, ce_back * scale, cd, back_rise)

    cd, scale = body.crotch_depth, 1.0
    if body.crotch_length is not None:
        target = body.crotch_length + np.pi * CLOTH_OFFSET
        deepest = max(min(cd + 0.3, hem_depth - MIN_INSEAM), cd)
        cd = solve_monotone(total, target, cd, deepest)
        if abs(total(cd) - target) > 1e-4:  # short of it at the deepest, or past it at the shallowest
            scale = solve_monotone(lambda k: total(cd, k), target, 0.3, 4.0)
    return {"depth": cd, "ce_front": ce_front * scale, "ce_back": ce_back * scale}


def _trouser_outline(name, a, wf, ce, cd, hip_d, bottom, hw, rise, body: Body):
    """One panel in the front_l layout: crotch on the -u side, side seam on +u; hem at v = bottom
    from u = -hw[0] (inseam) to hw[1] (side seam)."""
    o = Outline((-hw[0], bottom))
    e = {"hem": o.line((hw[1], bottom), "hem")}
    e["side_lo"] = o.line((a, -hip_d), "side")
    e["side_up"] = o.quad((a, -0.35 * hip_d), (wf - a, 0.0), "side")
    e["waist"] = o.line((-a, rise), "waist")
    crotch_edge = _crotch_curve(a, ce, cd, rise)[1]
    e["crotch"] = o.cubic(*crotch_edge.controls, (-a - ce, -cd), "crotch")
    e["inseam"] = o.close_line("inseam")
    back = name.startswith("back")
    frame = "leg_l" if name.endswith("_l") else "leg_r"
    d = 1.1 * body.thigh / (2 * np.pi)
    pl = placement(frame, "waist" + name[-2:], BACK_ROT if back else FRONT_ROT,
                   (0.0, d if back else -d, 0.0), leg_wrap(cd))
    return o.panel(name, pl, "leg"), e


def skirt_panels(body: Body, *, style: str, length: float, ease: float, waist_ease: float,
                 flare: float = 0.0, fullness: float = 1.0, anchor_drop: float | None = None
                 ) -> tuple[list[Panel], Stitches, dict]:
    """Front and back skirt panels sewn at the sides. style: pencil | aline | circle.

    length: waist to hem (m). flare (aline): 0 = just enough to clear the hips, 1 = half circle.
    fullness (circle): 0.5 = half circle, 1 = full circle. anchor_drop: if given, the waist is
    placed this far below the neck base (dresses) instead of at the waist landmark. Returns
    (panels, stitches, waist edge index per panel)."""
    # the tape-measure waist plus the ease: snug over the cloth's thickness, so it holds there
    waist_len = body.waist * (1 + waist_ease)
    if style == "pencil":
        make = lambda n: _pencil(n, body, length, ease, waist_len)
        wrap = HIP_WRAP
    else:
        hip_d = min(body.hip_depth, 0.8 * length)
        f_min = max((body.hips * (1 + ease) - waist_len) / (2 * np.pi * hip_d), 0.12)
        f = (f_min + flare * max(0.5 - f_min, 0.0)) if style == "aline" else max(fullness, f_min)
        f = min(f, 1.0)
        make = lambda n: _sector(n, waist_len, length, f)
        wrap = Wrap(kind="cone", apex=(0.0, waist_len / (2 * np.pi * f)), total_angle=2 * np.pi * f)
    anchor, z = ("waist", 0.0) if anchor_drop is None else ("neck_base", -anchor_drop)
    d = body.hip_depth_offset
    panels, idx = [], {}
    for name, rot, y in (("skirt_front", FRONT_ROT, -d), ("skirt_back", BACK_ROT, d)):
        p, e = make(name)
        panels.append(Panel(name=name, vertices=p.vertices, edges=p.edges, label="body",
                            placement=placement("torso", anchor, rot, (0.0, y, z), wrap)))
        idx[name] = e
    st = Stitches()
    f, b = idx["skirt_front"], idx["skirt_back"]
    for seam in [k for k in f if k.startswith("side")]:
        opposite = seam[:-1] + ("-" if seam.endswith("+") else "+")
        if seam.endswith("+"):
            st.add("skirt_front", f[seam], "skirt_back", b[opposite])
            st.add("skirt_front", f[opposite], "skirt_back", b[seam])
    return panels, st, {n: idx[n]["waist"] for n in idx}


def _pencil(name, body: Body, length, ease, waist_len):
    """Straight skirt: waist to hip curve, straight sides to the hem (tapered slightly)."""
    hip_d = min(body.hip_depth, 0.6 * length)
    hip_half = max(body.hips * (1 + ease) / 4, waist_len / 4 + 0.01)
    hem_half = hip_half * (1.0 - 0.04 * min(length / body.waist_height, 1.0))
    wf = waist_len / 4
    o = Outline((-hem_half, -length))
    e = {"hem": o.line((hem_half, -length), "hem")}
    e["side_lo+"] = o.line((hip_half, -hip_d), "side")
    e["side_up+"] = o.quad((hip_half, -0.4 * hip_d), (wf, 0.0), "side")
    e["waist"] = o.line((-wf, 0.0), "waist")
    e["side_up-"] = o.quad((-hip_half, -0.4 * hip_d), (-hip_half, -hip_d), "side")
    e["side_lo-"] = o.close_line("side")
    return o.panel(name, placement("torso", "waist", FRONT_ROT, (0, 0, 0), None)), e


def _sector(name, waist_len, length, f):
    """Annular sector: half of a skirt of fullness f (its panels together span 2 pi f)."""
    phi = np.pi * f                            # this panel's angle
    rw = waist_len / (2 * np.pi * f)
    rh = rw + length
    apex = np.array([0.0, rw])
    pt = lambda r, a: tuple(apex + r * np.array([np.sin(a), -np.cos(a)]))
    o = Outline(pt(rh, -phi / 2))
    e = {"hem": o.arc(pt(rh, 0.0), pt(rh, phi / 2), "hem")}
    e["side+"] = o.line(pt(rw, phi / 2), "side")
    e["waist"] = o.arc(pt(rw, 0.0), pt(rw, -phi / 2), "waist")
    e["side-"] = o.close_line("side")
    return o.panel(name, placement("torso", "waist", FRONT_ROT, (0, 0, 0), None)), e


def waistband(body: Body, front: list[float], back: list[float], height: float,
              st: Stitches) -> tuple[list[Panel], dict]:
    """Front and back waistband strips (bottom edges split to match the garment's waist edges,
    listed left to right as seen from outside), sewn to each other at the sides."""
    d = body.waist * 1.1 / (2 * np.pi)
    pf, fi = band_panel("band_front", front, height,
                        placement("torso", "waist", FRONT_ROT, (0.0, -d, 0.0), HIP_WRAP))
    pb, bi = band_panel("band_back", back, height,
                        placement("torso", "waist", BACK_ROT, (0.0, d, 0.0), HIP_WRAP))
    st.add("band_front", fi["side+"], "band_back", bi["side-"])
    st.add("band_front", fi["side-"], "band_back", bi["side+"])
    return [pf, pb], {"band_front": fi, "band_back": bi}


def waist_lengths(panels: list[Panel], waist_idx: dict, names: list[str]) -> list[float]:
    """Lengths of the waist edges of the named panels, in the given order."""
    by = {p.name: p for p in panels}
    return [edge_len(by[n], waist_idx[n]) for n in names]
