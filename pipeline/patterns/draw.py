"""Pictures of the flat pattern: SVG (true curves) and PNG (pillow), panels laid out in rows,
each labelled with its name, edge labels and numbers, and stitched edge pairs drawn in the same
colour with their stitch number."""
from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np

from . import curves
from .model import Pattern

MARGIN = 0.06      # metres between panels
ROW_WIDTH = 2.4    # metres before wrapping to a new row


def _stitch_colours(pattern: Pattern) -> dict[tuple[str, int], tuple[int, str]]:
    """(panel, edge) -> (stitch number, '#rrggbb'), golden-ratio hues so neighbours differ."""
    out = {}
    for s, st in enumerate(pattern.stitches):
        r, g, b = colorsys.hsv_to_rgb((s * 0.618034) % 1.0, 0.75, 0.8)
        col = f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
        out[(st.a.panel, st.a.edge)] = (s, col)
        out[(st.b.panel, st.b.edge)] = (s, col)
    return out


def layout(pattern: Pattern) -> tuple[dict[str, np.ndarray], tuple[float, float]]:
    """Offset (2,) per panel so panels sit in rows without overlapping, and the total size (m).
    A panel point p is drawn at p + offset with the y axis pointing up."""
    offsets, x, y, row_h, width = {}, 0.0, 0.0, 0.0, 0.0
    for p in pattern.panels:
        pts = curves.panel_outline(p, 32)[0]
        lo, hi = pts.min(0), pts.max(0)
        w, h = hi - lo
        if x > 0 and x + w > ROW_WIDTH:
            x, y, row_h = 0.0, y - row_h - MARGIN, 0.0
        offsets[p.name] = np.array([x - lo[0], y - hi[1]])
        x += w + MARGIN
        row_h, width = max(row_h, h), max(width, x)
    return offsets, (width, -y + row_h)


def _centroid(pts: np.ndarray) -> np.ndarray:
    a = curves.polygon_area(pts)
    x, y = pts[:, 0], pts[:, 1]
    c = x * np.roll(y, -1) - np.roll(x, -1) * y
    if abs(a) < 1e-12:
        return pts.mean(0)
    return np.array([((x + np.roll(x, -1)) * c).sum(), ((y + np.roll(y, -1)) * c).sum()]) / (6 * a)


def _edge_mid_and_inward(panel, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint of edge i and the unit normal pointing into the (counter-clockwise) panel."""
    pts = curves.resample_edge(*panel.edge_endpoints(i), panel.edges[i], 2)
    tangent = pts[2] - pts[0]
    n = np.array([-tangent[1], tangent[0]]) / max(np.linalg.norm(tangent), 1e-12)
    return pts[1], n if curves.panel_area(panel) > 0 else -n


def pattern_svg(pattern: Pattern, px_per_m: float = 400.0) -> str:
    """SVG document of the flat pattern (1 m = px_per_m pixels)."""
    offsets, (W, H) = layout(pattern)
    cols = _stitch_colours(pattern)
    S = px_per_m
    tx = lambda p, off: f"{(p[0] + off[0] + MARGIN) * S:.2f},{(-(p[1] + off[1]) + MARGIN) * S:.2f}"
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{(W + 2 * MARGIN) * S:.0f}" '
           f'height="{(H + 2 * MARGIN) * S:.0f}" font-family="sans-serif">',
           f'<title>{pattern.name} ({pattern.garment_type})</title>',
           '<rect width="100%" height="100%" fill="white"/>']
    for p in pattern.panels:
        off = offsets[p.name]
        d = [f"M{tx(p.vertices[0], off)}"]
        for i, e in enumerate(p.edges):
            a, b = p.edge_endpoints(i)
            if e.kind == "line":
                d.append(f"L{tx(b, off)}")
            elif e.kind == "quadratic":
                d.append(f"Q{tx(e.controls[0], off)} {tx(b, off)}")
            elif e.kind == "cubic":
                d.append(f"C{tx(e.controls[0], off)} {tx(e.controls[1], off)} {tx(b, off)}")
            else:
                r, large, right = curves.arc_to_radius_flags(a, e.controls[0], b)
                # right-bulging = counter-clockwise with y up = sweep-flag 0 once the screen flips y
                d.append(f"A{r * S:.2f},{r * S:.2f} 0 {int(large)} {int(not right)} {tx(b, off)}")
        out.append(f'<path d="{" ".join(d)} Z" fill="#eef3fb" stroke="#334" stroke-width="1.2"/>')
        for i, e in enumerate(p.edges):
            if (p.name, i) in cols:
                s, col = cols[(p.name, i)]
                poly = curves.dense_edge(*p.edge_endpoints(i), e, 32)
                pts = " ".join(tx(q, off) for q in poly)
                out.append(f'<polyline points="{pts}" fill="none" stroke="{col}" stroke-width="3"/>')
            mid, n = _edge_mid_and_inward(p, i)
            text = f"{i}:{e.label}" + (f" s{cols[(p.name, i)][0]}" if (p.name, i) in cols else "")
            out.append(f'<text x="{tx(mid + 0.025 * n, off).split(",")[0]}" y="{tx(mid + 0.025 * n, off).split(",")[1]}" '
                       f'font-size="9" text-anchor="middle" fill="#555">{text}</text>')
        c = _centroid(curves.panel_outline(p, 32)[0])
        x, y = tx(c, off).split(",")
        out.append(f'<text x="{x}" y="{y}" font-size="16" font-weight="bold" text-anchor="middle">{p.name}</text>')
    out.append("</svg>")
    return "\n".join(out)


def write_pattern_svg(pattern: Pattern, path) -> Path:
    path = Path(path)
    path.write_text(pattern_svg(pattern))
    return path


def write_pattern_png(pattern: Pattern, path, px_per_m: float = 300.0) -> Path:
    """PNG picture of the flat pattern drawn with pillow (curves as polylines)."""
    from PIL import Image, ImageDraw, ImageFont

    offsets, (W, H) = layout(pattern)
    cols = _stitch_colours(pattern)
    S = px_per_m
    img = Image.new("RGB", (int((W + 2 * MARGIN) * S), int((H + 2 * MARGIN) * S)), "white")
    dr = ImageDraw.Draw(img)
    try:
        big, small = ImageFont.load_default(size=18), ImageFont.load_default(size=11)
    except TypeError:  # pillow without FreeType
        big = small = ImageFont.load_default()
    px = lambda q, off: [((x + off[0] + MARGIN) * S, (-(y + off[1]) + MARGIN) * S) for x, y in np.atleast_2d(q)]
    for p in pattern.panels:
        off = offsets[p.name]
        outline = curves.panel_outline(p, 48)[0]
        dr.polygon(px(outline, off), fill=(236, 242, 251), outline=(50, 50, 70))
        for i, e in enumerate(p.edges):
            if (p.name, i) in cols:
                s, col = cols[(p.name, i)]
                dr.line(px(curves.dense_edge(*p.edge_endpoints(i), e, 32), off), fill=col, width=4)
            mid, n = _edge_mid_and_inward(p, i)
            text = f"{i}:{e.label}" + (f" s{cols[(p.name, i)][0]}" if (p.name, i) in cols else "")
            dr.text(px(mid + 0.03 * n, off)[0], text, fill=(80, 80, 80), font=small, anchor="mm")
        dr.text(px(_centroid(outline), off)[0], p.name, fill=(0, 0, 0), font=big, anchor="mm")
    path = Path(path)
    img.save(path)
    return path
