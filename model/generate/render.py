"""Pictures of generated samples: body and garment in two colours, front | side, strips of
several samples side by side (interpolation, edits, animation), and reconstructions next to
their reference points, coloured by error (evaluation)."""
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


def _view(lo: np.ndarray, hi: np.ndarray, size: int) -> tuple[int, int, float, np.ndarray]:
    """Panel height, width, pixels per metre and centre framing the box [lo, hi]."""
    h, w = size, size * 3 // 4
    extent = max(hi[2] - lo[2], (hi[0] - lo[0]) * h / w, (hi[1] - lo[1]) * h / w)
    return h, w, 0.92 * h / max(extent, 1e-9), 0.5 * (lo + hi)


#: (right, up, forward) of the two views: front (looking along +Y) and side (along +X).
VIEWS = ((np.eye(3)[0], np.eye(3)[2], np.eye(3)[1]), (-np.eye(3)[1], np.eye(3)[2], np.eye(3)[0]))


def render_meshes(meshes: Sequence[Mesh], colours: Sequence[np.ndarray], size: int = 384,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(size, 2 * (3 size // 4), 3) uint8 front | side view of several meshes together.
    colours: one RGB (3,) per mesh, or one RGB per face (F, 3)."""
    keep = [k for k, (_, f) in enumerate(meshes) if len(f)]
    meshes = [(np.asarray(meshes[k][0], np.float64), np.asarray(meshes[k][1], np.int64)) for k in keep]
    colours = [colours[k] for k in keep]
    if not meshes:
        return np.full((size, 2 * (size * 3 // 4), 3), 255, np.uint8)
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes])
    v = np.concatenate([m[0] for m in meshes])
    f = np.concatenate([m[1] + o for m, o in zip(meshes, offsets)])
    col = np.concatenate([np.broadcast_to(np.asarray(c, float), (len(m[1]), 3)) for m, c in zip(meshes, colours)])
    lo, hi = bounds if bounds is not None else (v.min(0), v.max(0))
    h, w, scale, centre = _view(lo, hi, size)
    return np.concatenate([_shade(v, f, col, r, u, fw, scale, centre, h, w) for r, u, fw in VIEWS], axis=1)


def render_points(points: np.ndarray, colour: np.ndarray, size: int = 384,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Front | side view (as ``render_meshes``) of a point set (N, 3), one pixel per point,
    darker with depth (nearest points drawn last)."""
    p = np.asarray(points, np.float64)
    lo, hi = bounds if bounds is not None else (p.min(0), p.max(0))
    h, w, scale, centre = _view(lo, hi, size)
    panels = []
    for right, up, forward in VIEWS:
        img = np.full((h, w, 3), 255.0)
        x = np.round((p @ right - centre @ right) * scale + w / 2).astype(np.int64)
        y = np.round(-(p @ up - centre @ up) * scale + h / 2).astype(np.int64)
        depth = p @ forward
        order = np.argsort(-depth)  # far first: near points overwrite them
        inside = (x[order] >= 0) & (x[order] < w) & (y[order] >= 0) & (y[order] < h)
        order = order[inside]
        span = max(float(np.ptp(depth)), 1e-9)
        tone = 1.0 - 0.5 * (depth[order] - depth.min()) / span
        img[y[order], x[order]] = tone[:, None] * np.asarray(colour, float)
        panels.append(img.astype(np.uint8))
    return np.concatenate(panels, axis=1)


#: Error colour ramp: at or below ERROR_GOOD (m) blue-grey, at or above ERROR_BAD red.
ERROR_GOOD, ERROR_BAD = 0.005, 0.02
GOOD_RGB, BAD_RGB = np.array([150.0, 190.0, 230.0]), np.array([230.0, 60.0, 40.0])


def error_colours(error: np.ndarray) -> np.ndarray:
    """(F, 3) RGB of per-face errors (F,) m on the ERROR_GOOD..ERROR_BAD ramp."""
    t = np.clip((np.asarray(error, float) - ERROR_GOOD) / (ERROR_BAD - ERROR_GOOD), 0.0, 1.0)[:, None]
    return (1.0 - t) * GOOD_RGB + t * BAD_RGB


def render_comparison_png(meshes: Sequence[Mesh], face_errors: Sequence[np.ndarray], reference: np.ndarray,
                          path: str | Path, size: int = 320) -> Path:
    """Reconstruction (front | side, faces coloured by their distance to the reference:
    ERROR_GOOD blue-grey .. ERROR_BAD red) beside the reference points (front | side), framed
    alike."""
    from PIL import Image

    ref = np.asarray(reference, np.float64)
    allv = np.concatenate([ref] + [np.asarray(v, np.float64) for v, f in meshes if len(f)])
    bounds = (allv.min(0), allv.max(0))
    left = render_meshes(meshes, [error_colours(e) for e in face_errors], size, bounds)
    right = render_points(ref, np.array([90.0, 90.0, 90.0]), size, bounds)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate([left, np.full((size, 8, 3), 255, np.uint8), right], axis=1)).save(path)
    return path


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
