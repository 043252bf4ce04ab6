"""Pictures of drapes: orthographic front and back views of the body and the garment together
(numpy z-buffer via ``model.body.preview.rasterize``, flat shading), and strips of posed frames.

Views (Z up, -Y forward): the front view looks along +Y at the body's front, the back view along
-Y at its back. The garment is drawn in a warm colour, the body in the preview's blue-grey, so a
sunk-in garment shows as body colour where cloth should be.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

BODY_RGB = np.array([178.0, 190.0, 214.0])
GARMENT_RGB = np.array([214.0, 112.0, 74.0])
BACKGROUND = 255.0


def _normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)


def _scene(body_v, body_f, cloth_v, cloth_f):
    """One mesh of body + garment: vertices (V, 3), faces (F, 3), colour per face (F, 3)."""
    bv, cv = np.asarray(body_v, np.float64), np.asarray(cloth_v, np.float64)
    bf, cf = np.asarray(body_f, np.int64), np.asarray(cloth_f, np.int64)
    v = np.concatenate([bv, cv])
    f = np.concatenate([bf, cf + len(bv)])
    rgb = np.concatenate([np.broadcast_to(BODY_RGB, (len(bf), 3)), np.broadcast_to(GARMENT_RGB, (len(cf), 3))])
    return v, f, rgb


def _view(v, f, rgb, right, up, forward, scale, centre, height, width) -> np.ndarray:
    """One shaded view (height, width, 3) uint8; the smallest depth along `forward` wins."""
    from model.body.preview import rasterize

    x = (v @ right - centre @ right) * scale + width / 2
    y = -(v @ up - centre @ up) * scale + height / 2
    face = rasterize(x, y, v @ forward, f, height, width)
    light = -forward + 0.5 * up - 0.3 * right
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.abs(_normals(v, f) @ light)  # abs: cloth is seen from both sides
    img = np.full((height, width, 3), BACKGROUND)
    hit = face >= 0
    img[hit] = shade[face[hit], None] * rgb[face[hit]]
    return np.clip(img, 0, 255).astype(np.uint8)


def _frame(v: np.ndarray, height: int, width: int, bounds=None):
    """(centre (3,), scale px/m) fitting the vertices (or the given (lo, hi) bounds)."""
    lo, hi = (v.min(0), v.max(0)) if bounds is None else bounds
    centre = 0.5 * (lo + hi)
    extent = max(hi[2] - lo[2], (hi[0] - lo[0]) * height / width, (hi[1] - lo[1]) * height / width)
    return centre, 0.94 * height / max(extent, 1e-9)


def render_front_back(body_v, body_f, cloth_v, cloth_f, size: int = 512, bounds=None) -> np.ndarray:
    """(size, 2 * (3 size // 4), 3) uint8: front view | back view of body (V, 3) + garment (N, 3)."""
    v, f, rgb = _scene(body_v, body_f, cloth_v, cloth_f)
    height, width = int(size), int(size) * 3 // 4
    centre, scale = _frame(v, height, width, bounds)
    ex, ey, ez = np.eye(3)
    front = _view(v, f, rgb, ex, ez, ey, scale, centre, height, width)
    back = _view(v, f, rgb, -ex, ez, -ey, scale, centre, height, width)
    return np.concatenate([front, back], axis=1)


def write_drape_png(path, body_v, body_f, cloth_v, cloth_f, size: int = 512) -> Path:
    """Write the front | back picture of one drape as PNG; returns the path."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(render_front_back(body_v, body_f, cloth_v, cloth_f, size)).save(path)
    return path


def write_strip_png(path, frames: Sequence[tuple[np.ndarray, np.ndarray]], body_f, cloth_f,
                    size: int = 384) -> Path:
    """Write a strip of front views, one per (body_v, cloth_v) frame, at one common scale."""
    from PIL import Image

    allv = np.concatenate([np.concatenate([b, c]) for b, c in frames])
    height, width = int(size), int(size) * 3 // 4
    centre, scale = _frame(allv, height, width)
    ex, ey, ez = np.eye(3)
    tiles = []
    for body_v, cloth_v in frames:
        v, f, rgb = _scene(body_v, body_f, cloth_v, cloth_f)
        tiles.append(_view(v, f, rgb, ex, ez, ey, scale, centre, height, width))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(tiles, axis=1)).save(path)
    return path
