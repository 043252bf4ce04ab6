"""Training curves as PNG with pillow alone (matplotlib is not a dependency): one panel per
stage, every loss term against the step, log-scaled y."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127)]


def _ticks(lo: float, hi: float) -> list[tuple[float, str]]:
    """(log10 value, label) ticks between lo and hi: decades, plus 2x and 5x within a decade
    or two so that every panel gets labels."""
    first, last = math.floor(lo), math.ceil(hi)
    mantissas = (1, 2, 5) if last - first <= 2 else (1,)
    step = max(1, (last - first) // 6)
    out = []
    for e in range(first, last + 1, step):
        for m in mantissas:
            t = e + math.log10(m)
            if lo <= t <= hi:
                out.append((t, f"{m}e{e}"))
    return out


def line_panel(draw, box: tuple[int, int, int, int], title: str, x: np.ndarray,
               series: dict[str, np.ndarray]) -> None:
    """One panel into ``box`` (left, top, right, bottom) of a PIL ImageDraw: log10 y axis."""
    left, top, right, bottom = box
    px0, py0, px1, py1 = left + 58, top + 22, right - 110, bottom - 28
    draw.text((left + 6, top + 4), title, fill=(0, 0, 0))
    draw.rectangle([px0, py0, px1, py1], outline=(0, 0, 0))
    # zeros (a term that is exactly 0, e.g. no collisions) would stretch a log axis: floor them
    positive = [v[v > 0] for v in series.values() if len(v)]
    floor = min((float(p.min()) for p in positive if len(p)), default=1e-12) / 2
    logs = {k: np.log10(np.clip(v, floor, None)) for k, v in series.items() if len(v)}
    if not logs or len(x) == 0:
        return
    lo = min(float(v.min()) for v in logs.values())
    hi = max(float(v.max()) for v in logs.values())
    if hi - lo < 1e-6:
        lo, hi = lo - 0.5, hi + 0.5
    x_lo, x_hi = float(x.min()), float(max(x.max(), x.min() + 1))

    def to_px(xs, ys):
        u = px0 + (xs - x_lo) / (x_hi - x_lo) * (px1 - px0)
        v = py1 - (ys - lo) / (hi - lo) * (py1 - py0)
        return list(zip(u.tolist(), v.tolist()))
    # 1. Axes: decade grid lines and step labels.
    for t, label in _ticks(lo, hi):
        (_, yv), = to_px(np.array([x_lo]), np.array([t]))
        draw.line([px0, yv, px1, yv], fill=(225, 225, 225))
        draw.text((left + 4, yv - 6), label, fill=(0, 0, 0))
    draw.text((px0, py1 + 6), f"{int(x_lo)}", fill=(0, 0, 0))
    draw.text((px1 - 40, py1 + 6), f"{int(x_hi)} steps", fill=(0, 0, 0))
    # 2. One polyline per series, with its legend entry.
    for k, (name, ys) in reversed(list(enumerate(logs.items()))):  # first series (total) on top
        colour = COLOURS[k % len(COLOURS)]
        pts = to_px(x[:len(ys)], ys)
        if len(pts) > 1:
            draw.line(pts, fill=colour, width=2)
        draw.line([px1 + 8, py0 + 8 + 14 * k, px1 + 24, py0 + 8 + 14 * k], fill=colour, width=2)
        draw.text((px1 + 28, py0 + 2 + 14 * k), name, fill=(0, 0, 0))


def training_curves_png(history: dict[str, Sequence[Sequence[float]]], columns: dict[str, list[str]],
                        path: str | Path, panel: tuple[int, int] = (520, 260)) -> Path:
    """Write one panel per stage (rows of [step, total, term...] under ``columns``) as a PNG."""
    from PIL import Image, ImageDraw

    order = ("identity", "clothing", "shape", "skinning", "pose")
    stages = sorted((s for s in history if history[s]), key=lambda s: order.index(s) if s in order else 99)
    cols = 2
    rows = max(1, math.ceil(len(stages) / cols))
    img = Image.new("RGB", (panel[0] * cols, panel[1] * rows), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    for k, stage in enumerate(stages):
        data = np.asarray(history[stage], dtype=np.float64)
        names = columns.get(stage) or ["step", "total"] + [f"t{j}" for j in range(data.shape[1] - 2)]
        series = {names[j]: data[:, j] for j in range(1, data.shape[1])}
        r, c = divmod(k, cols)
        box = (c * panel[0], r * panel[1], (c + 1) * panel[0], (r + 1) * panel[1])
        line_panel(draw, box, f"{stage} loss", data[:, 0], series)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path
