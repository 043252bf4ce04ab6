"""Preview pictures of bodies: orthographic front and side views, flat shading, a numpy z-buffer
rasteriser, written as PNG with pillow.

Front view: the camera looks along +Y at the body's front (the body's left on the image right).
Side view: the camera looks along +X at the body's right side (the body faces the image right).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

BACKGROUND = (255, 255, 255)
BODY_RGB = np.array([178.0, 190.0, 214.0])


def _face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)


def _candidates(x, y, z, f, lo, size, height, width):
    """Pixels (index, depth, face) covered by faces whose bounding box fits size x size."""
    dy, dx = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    px = lo[:, None, 0] + dx.reshape(1, -1)  # (F, S*S) pixel columns
    py = lo[:, None, 1] + dy.reshape(1, -1)
    cx, cy = px + 0.5, py + 0.5  # pixel centres
    x0, x1, x2 = (x[f[:, k]][:, None] for k in range(3))
    y0, y1, y2 = (y[f[:, k]][:, None] for k in range(3))
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    # Edge functions, normalised by the signed area: barycentrics of every candidate pixel.
    w0 = ((x1 - cx) * (y2 - cy) - (x2 - cx) * (y1 - cy)) / area
    w1 = ((x2 - cx) * (y0 - cy) - (x0 - cx) * (y2 - cy)) / area
    w2 = 1.0 - w0 - w1
    inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0) & (px < width) & (py < height) & (px >= 0) & (py >= 0)
    depth = w0 * z[f[:, 0]][:, None] + w1 * z[f[:, 1]][:, None] + w2 * z[f[:, 2]][:, None]
    face = np.broadcast_to(np.arange(len(f))[:, None], inside.shape)
    return (py * width + px)[inside], depth[inside], face[inside]


def rasterize(x: np.ndarray, y: np.ndarray, z: np.ndarray, faces: np.ndarray, height: int,
              width: int) -> np.ndarray:
    """Face index per pixel (height, width), -1 for background; x, y pixel coordinates (V,)
    (y down), z depth (V,), the smallest depth wins."""
    f = np.asarray(faces, np.int64)
    xs, ys = x[f], y[f]
    # 1. Drop degenerate and off-screen faces; bucket the rest by bounding-box size (powers of 2)
    #    so that each face tests only about its own area in pixels.
    area = (xs[:, 1] - xs[:, 0]) * (ys[:, 2] - ys[:, 0]) - (xs[:, 2] - xs[:, 0]) * (ys[:, 1] - ys[:, 0])
    lo = np.floor(np.stack([xs.min(1), ys.min(1)], 1)).astype(np.int64)
    hi = np.floor(np.stack([xs.max(1), ys.max(1)], 1)).astype(np.int64)
    keep = (np.abs(area) > 1e-12) & (hi[:, 0] >= 0) & (hi[:, 1] >= 0) & (lo[:, 0] < width) & (lo[:, 1] < height)
    extent = (hi - lo).max(1) + 1
    pix, dep, fid = [], [], []
    size = 1
    while keep.any():
        sel = keep & (extent <= size)
        if sel.any():
            idx = np.nonzero(sel)[0]
            p, d, k = _candidates(x, y, z, f[idx], lo[idx], size, height, width)
            pix.append(p), dep.append(d), fid.append(idx[k])
            keep &= ~sel
        size *= 2
    image = -np.ones(height * width, np.int64)
    if pix:
        # 2. Z-buffer: for each pixel keep the nearest candidate.
        p, d, k = np.concatenate(pix), np.concatenate(dep), np.concatenate(fid)
        order = np.lexsort((d, p))
        first = np.unique(p[order], return_index=True)[1]
        image[p[order][first]] = k[order][first]
    return image.reshape(height, width)


def _view(v, f, normals, right, up, forward, scale, centre, height, width):
    """One shaded view (height, width, 3) uint8."""
    x = (v @ right - centre @ right) * scale + width / 2
    y = -(v @ up - centre @ up) * scale + height / 2
    z = v @ forward
    faces_px = rasterize(x, y, z, f, height, width)
    light = -forward + 0.5 * up - 0.3 * right  # from the camera, a little above and left
    light /= np.linalg.norm(light)
    shade = 0.3 + 0.7 * np.abs(normals @ light)  # abs: render either face orientation
    rgb = np.empty((height, width, 3))
    rgb[:] = BACKGROUND
    hit = faces_px >= 0
    rgb[hit] = shade[faces_px[hit], None] * BODY_RGB
    return np.clip(rgb, 0, 255).astype(np.uint8)


def render_front_side(vertices: np.ndarray, faces: np.ndarray, size: int = 512) -> np.ndarray:
    """(size, 2 * (3 size // 4), 3) uint8 image: front view | side view, same scale."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    height, width = int(size), int(size) * 3 // 4
    lo, hi = v.min(0), v.max(0)
    centre = 0.5 * (lo + hi)
    extent = max(hi[2] - lo[2], (hi[0] - lo[0]) * height / width, (hi[1] - lo[1]) * height / width)
    scale = 0.92 * height / max(extent, 1e-9)
    normals = _face_normals(v, f)
    ex, ey, ez = np.eye(3)
    front = _view(v, f, normals, ex, ez, ey, scale, centre, height, width)
    side = _view(v, f, normals, -ey, ez, ex, scale, centre, height, width)
    return np.concatenate([front, side], axis=1)


def render_front_side_png(vertices: np.ndarray, faces: np.ndarray, path: str | Path,
                          size: int = 512) -> Path:
    """Write the front | side preview of one body (vertices (V, 3) m, faces (F, 3)) as PNG."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(render_front_side(vertices, faces, size)).save(path)
    return path
