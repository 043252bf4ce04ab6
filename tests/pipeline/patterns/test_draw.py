"""Pattern pictures: a well-formed SVG with every panel labelled, and a non-empty PNG."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pipeline.patterns import build_pattern, pattern_svg, write_pattern_png, write_pattern_svg

from .conftest import SMALL


def test_svg_has_every_panel_and_stitch(tmp_path):
    p = build_pattern({"type": "dress", "skirt_style": "circle", "sleeves": True}, SMALL)
    root = ET.fromstring(pattern_svg(p))
    ns = "{http://www.w3.org/2000/svg}"
    texts = [t.text for t in root.iter(f"{ns}text")]
    assert all(panel.name in texts for panel in p.panels)
    assert len(list(root.iter(f"{ns}path"))) == len(p.panels)
    assert len(list(root.iter(f"{ns}polyline"))) == 2 * len(p.stitches)  # both sides of each seam
    assert any("A" in path.get("d") for path in root.iter(f"{ns}path"))  # circle-skirt arcs stay arcs
    assert write_pattern_svg(p, tmp_path / "p.svg").read_text().startswith("<svg")


def test_png_is_drawn(tmp_path):
    from PIL import Image

    p = build_pattern({"type": "trousers"}, SMALL)
    img = np.asarray(Image.open(write_pattern_png(p, tmp_path / "p.png")).convert("RGB"))
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert (img == [236, 242, 251]).all(axis=2).mean() > 0.1  # panel fill covers a good part
    assert (img.sum(axis=2) < 200).any()  # dark outline / text


def _svg_arc_midpoint(x1, y1, r, large, sweep, x2, y2):
    """Midpoint of an SVG elliptical arc (circle, no rotation), per the SVG spec's endpoint to
    centre conversion (appendix F.6.5)."""
    hx, hy = (x1 - x2) / 2, (y1 - y2) / 2
    k = np.sqrt(max(r * r - hx * hx - hy * hy, 0.0) / (hx * hx + hy * hy)) * (1 if large != sweep else -1)
    cx, cy = k * hy + (x1 + x2) / 2, -k * hx + (y1 + y2) / 2
    t1 = np.arctan2(y1 - cy, x1 - cx)
    dt = (np.arctan2(y2 - cy, x2 - cx) - t1) % (2 * np.pi)
    dt = dt if sweep else dt - 2 * np.pi
    return cx + r * np.cos(t1 + dt / 2), cy + r * np.sin(t1 + dt / 2)


def test_svg_arcs_bulge_the_right_way():
    import re

    p = build_pattern({"type": "skirt", "style": "circle", "fullness": 0.6}, SMALL)
    svg = pattern_svg(p, px_per_m=100.0)
    panel = p.panels[0]
    hem = panel.edges[0]
    path = next(re.finditer(r'<path d="M([-\d.]+),([-\d.]+) A([\d.]+),[\d.]+ 0 (\d) (\d) ([-\d.]+),([-\d.]+)', svg))
    x1, y1, r, large, sweep, x2, y2 = (float(g) for g in path.groups())
    mx, my = _svg_arc_midpoint(x1, y1, r, int(large), int(sweep), x2, y2)
    # the drawing maps (u, v) -> ((u + du) * 100, -(v + dv) * 100): compare with the true halfway point
    du, dv = x1 / 100 - panel.vertices[0][0], -y1 / 100 - panel.vertices[0][1]
    assert (mx / 100 - du, -my / 100 - dv) == pytest.approx(hem.controls[0], abs=1e-3)
