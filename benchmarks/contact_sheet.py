"""Pictures for benchmarks/coverage.py: one front-view thumbnail per cell and contact sheets.

A thumbnail is the front view of `pipeline.sim.render.render_front_back` (body blue-grey,
garment warm) at fixed bounds shared by a sheet's column, so body sizes compare. A sheet is a
grid of thumbnails with row labels on the left and column labels on top; a failed cell gets a
thick red border and its reason in red under the picture, a passed one a thin grey border and
"ok" in green; a skipped cell (its drape failed) is a grey tile saying why.

Without Pillow (e.g. on the GPU machine) thumbnails are stored as .npy and the sheets are
skipped: rerun the same command on a machine with Pillow over the copied --out folder (every
cell is then cached) to draw them.
"""
from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

RED, GREEN, GREY, INK = (215, 25, 25), (40, 140, 60), (150, 150, 150), (20, 20, 20)
TEXT_LINES = 3  # lines of reason text under each thumbnail
_GATE = re.compile(r"^(\S+) .* > (\S+) \((\w+)\)$")  # check_quality: "<value> <what> > <limit> (<metric>)"


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def thumbnail(body_v: np.ndarray, body_f: np.ndarray, cloth_v: np.ndarray | None, cloth_f: np.ndarray | None,
              bounds: tuple[np.ndarray, np.ndarray], size: int) -> np.ndarray:
    """(size, 3 size // 4, 3) uint8 front view of the body (V, 3) and garment (N, 3) (None: body
    alone) inside bounds (lo (3,), hi (3,)). Garment faces with non-finite vertices are dropped
    (a NaN failure still shows what is left)."""
    from pipeline.sim import render_front_back

    if cloth_v is None or cloth_f is None:
        cloth_v, cloth_f = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    cloth_v = np.asarray(cloth_v, np.float64)
    cloth_f = np.asarray(cloth_f, np.int64)
    finite = np.isfinite(cloth_v).all(1)
    cloth_f = cloth_f[finite[cloth_f].all(1)] if len(cloth_f) else cloth_f
    cloth_v = np.where(finite[:, None], cloth_v, 0.0)
    lo, hi = np.asarray(bounds[0], np.float64), np.asarray(bounds[1], np.float64)
    # Far-flung (exploded) cloth only costs raster time outside the view: clip it to a margin.
    cloth_v = np.clip(cloth_v, lo - (hi - lo), hi + (hi - lo))
    img = render_front_back(body_v, body_f, cloth_v, cloth_f, size=size, bounds=(lo, hi))
    return img[:, : img.shape[1] // 2]


def save_image(stem: Path, img: np.ndarray) -> Path:
    """stem.png, or stem.npy where Pillow is missing."""
    try:
        from PIL import Image
    except ImportError:
        np.save(stem.with_suffix(".npy"), img)
        return stem.with_suffix(".npy")
    Image.fromarray(img).save(stem.with_suffix(".png"))
    return stem.with_suffix(".png")


def load_image(stem: Path) -> np.ndarray | None:
    from PIL import Image

    if stem.with_suffix(".png").exists():
        return np.asarray(Image.open(stem.with_suffix(".png")).convert("RGB"))
    return np.load(stem.with_suffix(".npy")) if stem.with_suffix(".npy").exists() else None


def short_reason(reason: str) -> str:
    """A few words for a sheet: 'self_intersection_ratio 0.041>0.03', 'explosion: vertex speed ...'."""
    r = reason
    for prefix in ("quality gate: ", "simulation failed: "):
        r = r[len(prefix):] if r.startswith(prefix) else r
    m = _GATE.match(r)
    if m:
        return f"{m.group(3)} {m.group(1)}>{m.group(2)}"
    return re.sub(r"\b\w+(Error|Exception): ", "", r)[:90]


def write_sheet(path, row_labels: Sequence[str], col_labels: Sequence[str],
                tiles: Sequence[Sequence[dict]], size: int, title: str = "") -> Path:
    """Write a contact sheet PNG. tiles[r][c]: {"image": (size, 3 size // 4, 3) uint8 or None
    (a grey tile with the text), "ok": bool or None (skipped), "text": short line(s),
    "blank": True for an empty slot}."""
    from PIL import Image, ImageDraw

    th, tw = int(size), int(size) * 3 // 4
    font, small = _font(13), _font(11)
    cell_w, cell_h = tw + 8, th + 8 + TEXT_LINES * 13 + 4
    left, top = 150, 34 + (18 if title else 0)
    width = max(left + cell_w * len(col_labels) + 4, int(font.getlength(title)) + 12 if title else 0)
    sheet = Image.new("RGB", (width, top + cell_h * len(row_labels) + 4), "white")
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((6, 4), title, fill=INK, font=font)
    for c, name in enumerate(col_labels):
        draw.multiline_text((left + c * cell_w + 4, top - 30), "\n".join(textwrap.wrap(name, 24)[:2]), fill=INK,
                            font=small)
    for r, name in enumerate(row_labels):
        y0 = top + r * cell_h
        draw.multiline_text((6, y0 + th // 2 - 14), "\n".join(textwrap.wrap(name, 20)[:4]), fill=INK, font=font)
        for c, t in enumerate(tiles[r]):
            if t.get("blank"):
                continue
            x0, ok, img = left + c * cell_w, t.get("ok"), t.get("image")
            if img is None:
                img = np.full((th, tw, 3), 235, np.uint8)
            sheet.paste(Image.fromarray(np.ascontiguousarray(img[:th, :tw])), (x0 + 4, y0 + 4))
            colour, w = (RED, 4) if ok is False else (GREY, 1)
            draw.rectangle([x0 + 4 - w, y0 + 4 - w, x0 + 3 + tw + w, y0 + 3 + th + w], outline=colour, width=w)
            lines = textwrap.wrap(t.get("text", ""), max(8, tw // 6))[:TEXT_LINES]
            ink = GREEN if ok else (RED if ok is False else GREY)
            draw.multiline_text((x0 + 4, y0 + th + 8), "\n".join(lines), fill=ink, font=small, spacing=1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path


def write_coverage_sheets(recs: list[dict], bodies: list[str], poses: list[str], out: Path,
                          drape_px: int, pose_px: int, prefix: str = "") -> list[str]:
    """<prefix>drape_sheet.png (rows type/design, columns body; the reference cell on top) and
    <prefix>pose_sheet.png (rows type/design, columns body x pose) from coverage cell records
    (recs[0]: the reference; each with "dir" holding drape.png / pose_<name>.png)."""
    def tile(r, stem, ok_text, entry, prefix=""):
        if entry["ok"] is None:
            return {"image": None, "ok": None, "text": entry["reason"]}
        img = load_image(Path(r["dir"]) / stem) if entry["kind"] != "crash" else None
        text = ok_text if entry["ok"] else short_reason(entry["reason"])
        return {"image": img, "ok": bool(entry["ok"]), "text": prefix + text}

    def drape_text(r):
        return "ok" + (" (retry)" if r["drape"].get("rescued_by_retry") else "") + f" {r['drape']['seconds']:.0f}s"

    by_cell = {(r["type"], r["design_id"], r["body"]): r for r in recs[1:]}
    rows = list(dict.fromkeys((r["type"], r["design_id"]) for r in recs[1:]))
    ref = recs[0]
    tiles = [[tile(ref, "drape", drape_text(ref), ref["drape"], "(mean body) ")]
             + [{"blank": True}] * (len(bodies) - 1)]
    tiles += [[tile(by_cell[(t, d, b)], "drape", drape_text(by_cell[(t, d, b)]), by_cell[(t, d, b)]["drape"])
               for b in bodies] for t, d in rows]
    labels = ["reference: tshirt default on the mean body"] + [f"{t} {d}" for t, d in rows]
    files = [str(write_sheet(out / f"{prefix}drape_sheet.png", labels, bodies, tiles, drape_px,
                             "coverage: drapes at the product gates (red border = failed, with the reason)"))]
    if poses:
        cols = [f"{b} / {p}" for b in bodies for p in poses]
        tiles = [[tile(by_cell[(t, d, b)], f"pose_{p}", "ok", by_cell[(t, d, b)]["poses"][p])
                  for b in bodies for p in poses] for t, d in rows]
        files.append(str(write_sheet(out / f"{prefix}pose_sheet.png", [f"{t} {d}" for t, d in rows], cols, tiles, pose_px,
                                     "coverage: posed drapes (red border = failed the gate, grey = drape failed)")))
    return files
