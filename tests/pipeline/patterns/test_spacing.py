"""Gathers and darts as drawn: a seam gathered by 55% (GarmentCode's skirt onto its waistband) is
accepted from a file and spread evenly along both edges of the box mesh, 65% is still refused; a
narrow dart whose mouth has GarmentCode's 1.2 mm edges (sewn to the band's) triangulates at
15 mm where uniform spacing made 5 deg slivers, with stitch partners refined alike."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.patterns import (BoxMeshConfig, Edge, EdgeRef, Panel, Pattern, PatternError, Stitch, curves,
                               imported_box_mesh, triangulate_pattern, validate_pattern)
from pipeline.patterns.layout import min_corner_angle
from pipeline.patterns.spacing import BoundarySpacing, graded_fractions
from pipeline.patterns.stage import PatternsConfig
from pipeline.patterns.triangulate import triangle_angles, triangulate_polygon

from .gc_files import gc_spec


def _gathered_skirt(tmp_path, m, band_scale: float):
    """A pencil skirt file whose waistband is `band_scale` x as long as the skirt's waist: its
    waist seams gather by 1 - band_scale. Returns (path, indices of the gathered stitches)."""
    spec = gc_spec({"type": "skirt", "style": "pencil", "waistband": True}, m)
    for name in ("band_front", "band_back"):  # strips centred on u = 0: shrink them about it
        p = spec["pattern"]["panels"][name]
        p["vertices"] = [[band_scale * x, y] for x, y in p["vertices"]]
    gathered = [k for k, st in enumerate(spec["pattern"]["stitches"])
                if {st[0]["panel"][:4], st[1]["panel"][:4]} == {"band", "skir"}]
    path = tmp_path / f"gathered_{band_scale}.json"
    path.write_text(json.dumps(spec))
    return path, gathered


@pytest.mark.parametrize("h", [0.01, 0.015])
def test_gathered_seam_is_spread_evenly(anny_bodies, tmp_path, h):
    v, f, lm, m = anny_bodies["mean"]
    path, gathered = _gathered_skirt(tmp_path, m, 0.45)
    pattern, box, info = imported_box_mesh(path, v, f, lm, PatternsConfig(edge_length=h))
    assert info["min_angle"] == 20.0 and min(box.info["min_angle_deg"].values()) >= 20.0  # the usual bar
    assert len(gathered) == 2
    for k in gathered:
        st = pattern.stitches[k]
        P = box.stitch_pairs[box.stitch_id == k]
        skirt_col = 0 if st.a.panel.startswith("skirt") else 1
        d_skirt, d_band = (np.linalg.norm(np.diff(box.rest_uv[P[:, c]], axis=0), axis=1)
                           for c in (skirt_col, 1 - skirt_col))
        assert d_skirt.max() <= h * 1.001 and np.ptp(d_skirt) < 0.03 * d_skirt.mean()  # uniform on the longer edge
        np.testing.assert_allclose(d_band / d_skirt, 0.45, rtol=0.03)                 # gathered evenly


def test_gathers_beyond_60_percent_are_refused(anny_bodies, tmp_path):
    v, f, lm, m = anny_bodies["mean"]
    path, _ = _gathered_skirt(tmp_path, m, 0.35)
    with pytest.raises(PatternError, match=rf"file '{path}' is invalid.*65\.0% apart, more than 60%"):
        imported_box_mesh(path, v, f, lm)


def _darted_skirt(theta_deg: float = 12.0, depth: float = 0.12, mouth: float = 0.0012) -> Pattern:
    """A 0.3 x 0.5 m panel with a dart of tip angle theta cut into its top, a `mouth` edge either
    side of it (as GarmentCode writes darts), sewn to a 4 cm band split alike (tiny to tiny)."""
    w = depth * np.tan(np.radians(theta_deg) / 2)
    c = 0.15
    sv = [(0, 0), (0.3, 0), (0.3, 0.5), (c + w + mouth, 0.5), (c + w, 0.5), (c, 0.5 - depth), (c - w, 0.5),
          (c - w - mouth, 0.5), (0, 0.5)]
    skirt = Panel("skirt", vertices=sv, edges=tuple(Edge() for _ in sv))
    piece = c - w - mouth
    xs = np.cumsum([0.0, piece, mouth, mouth, piece])  # the band's bottom, left to right: edges 7, 6, 3, 2 of the skirt
    bv = [(x, 0.0) for x in xs] + [(xs[-1], 0.04), (0.0, 0.04)]
    band = Panel("band", vertices=bv, edges=tuple(Edge() for _ in bv))
    sew = [Stitch(EdgeRef("skirt", 4), EdgeRef("skirt", 5))]  # the dart's legs
    sew += [Stitch(EdgeRef("skirt", s), EdgeRef("band", b)) for s, b in ((7, 0), (6, 1), (3, 2), (2, 3))]
    return Pattern("darted", panels=(skirt, band), stitches=tuple(sew))


def test_narrow_dart_with_tiny_mouth_edges_meshes_at_15mm():
    h = 0.015
    pattern = _darted_skirt()
    validate_pattern(pattern)                          # the drafted rules: every seam equal to 1%
    assert min_corner_angle(pattern) > 80              # the reflex dart tip does not lower the bar
    # uniform spacing, as before: 1.2 mm mouth segments next to 15 mm ones make slivers no interior
    # point mends, below even the bar 0.8 x the 12 deg tip that imported files used to get
    uniform = BoundarySpacing(pattern, h, jump=np.inf)
    skirt = pattern.panel("skirt")
    b = np.concatenate([curves.resample_edge(*skirt.edge_endpoints(i), e, uniform.count(("skirt", i)))[:-1]
                        for i, e in enumerate(skirt.edges)])
    uv, tris = triangulate_polygon(b, h)
    assert triangle_angles(uv, tris).min() < 0.8 * 12
    meshes = triangulate_pattern(pattern, BoxMeshConfig(edge_length=h))
    for name, (uv, tris, _, _) in meshes.items():
        assert triangle_angles(uv, tris).min() >= 20.0, name
    sp = BoundarySpacing(pattern, h)
    for st in pattern.stitches:  # partners share their (graded) fractions, mirrored for reversed seams
        ta, tb = sp.fractions((st.a.panel, st.a.edge)), sp.fractions((st.b.panel, st.b.edge))
        np.testing.assert_allclose(ta, 1.0 - tb[::-1], atol=1e-12)
        assert len(meshes[st.a.panel][2][st.a.edge]) == len(meshes[st.b.panel][2][st.b.edge])
    graded = {k for k in sp.lengths if not sp.uniform(k)}
    assert ("skirt", 0) not in graded and ("skirt", 1) not in graded and ("band", 5) not in graded  # far away
    assert {("skirt", 2), ("skirt", 4), ("skirt", 7), ("band", 0), ("band", 3)} <= graded  # next to the mouths
    t = sp.fractions(("skirt", 4))  # the dart leg: 1.5x growth at most, from ~2 mm at the mouth to h
    seg = np.diff(t) * sp.lengths[("skirt", 4)]
    assert seg[0] < 0.004 and seg.max() <= h and (seg[1:] / seg[:-1]).max() < 1.6


def test_graded_fractions_of_an_ungraded_edge_are_uniform():
    np.testing.assert_allclose(graded_fractions(0.105, 0.01, 0.01, 0.01), np.linspace(0, 1, 12), atol=1e-9)
