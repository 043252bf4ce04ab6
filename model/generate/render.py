"""Pictures of generated samples: body and garment in two colours, front | side, and strips of
several samples side by side (interpolation, edits, animation)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

BODY_RGB = np.array([178.0, 190.0, 214.0])
GARMENT_RGB = np.array([214.0, 140.0, 110.0])
Mesh = tuple[np.ndarray, np.ndarray]


def _shade(v: np.ndarray, f: np.ndarray, colours: np.ndarray, right, up, forward, scale, centre, h, w):
    from model.body.preview import rasterize

    x = (v @ right - centre @ right) * scale + w / 2
    y = -(v @ up - centre @ up) * scale + h / 2
    face_px = rasterize(x, y, v @ forward, f, h, w)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    light = -forward + 0.5 * up - 0.3 * right
    shade = 0.3 + 0.7 * np.abs(n @ (light / np.linalg.norm(light)))
    img = np.full((h, w, 3), 255.0)
    hit = face_px >= 0
    img[hit] = shade[face_px[hit], None] * colours[face_px[hit]]
    return img.astype(np.uint8)


def render_meshes(meshes: Sequence[Mesh], colours: Sequence[np.ndarray], size: int = 384,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(size, 2 * (3 size // 4), 3) uint8 front | side view of several meshes together."""
    meshes = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in meshes if len(f)]
    if not meshes:
        return np.full((size, 2 * (size * 3 // 4), 3), 255, np.uint8)
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes])
    v = np.concatenate([m[0] for m in meshes])
    f = np.concatenate([m[1] + o for m, o in zip(meshes, offsets)])
    col = np.concatenate([np.repeat(np.asarray(c, float)[None], len(m[1]), 0) for m, c in zip(meshes, colours)])
    lo, hi = bounds if bounds is not None else (v.min(0), v.max(0))
    h, w = size, size * 3 // 4
    extent = max(hi[2] - lo[2], (hi[0] - lo[0]) * h / w, (hi[1] - lo[1]) * h / w)
    scale, centre = 0.92 * h / max(extent, 1e-9), 0.5 * (lo + hi)
    ex, ey, ez = np.eye(3)
    return np.concatenate([_shade(v, f, col, ex, ez, ey, scale, centre, h, w),
                           _shade(v, f, col, -ey, ez, ex, scale, centre, h, w)], axis=1)


def render_sample_png(body: Mesh, garment: Mesh, path: str | Path, size: int = 384) -> Path:
    """Front | side PNG of one clothed body."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(render_meshes([body, garment], [BODY_RGB, GARMENT_RGB], size)).save(path)
    return path


def render_strip_png(samples: Sequence[tuple[Mesh, Mesh]], path: str | Path, size: int = 256,
                     front_only: bool = True) -> Path:
    """One row of samples (body, garment) at a common scale, left to right."""
    from PIL import Image

    allv = np.concatenate([m[0] for s in samples for m in s if len(m[0])])
    bounds = (allv.min(0), allv.max(0))
    tiles = []
    for body, garment in samples:
        img = render_meshes([body, garment], [BODY_RGB, GARMENT_RGB], size, bounds)
        tiles.append(img[:, : img.shape[1] // 2] if front_only else img)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(tiles, axis=1)).save(path)
    return path
