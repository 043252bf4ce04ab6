"""A depth input's pinhole camera, used both ways: our points into its image, and meshes rendered
into depth maps (for the fit's silhouette IoU, depth error and residual picture, and for the
tests' synthetic depth inputs). OpenCV convention: camera x right, y down, z forward; pixel (row v, column u)
centres at integer coordinates. numpy only.

    u, v, z = project(points, camera)               # pixels, metres along the view
    depth = render_depth(vertices, faces, camera)   # (H, W) metres, 0 = background
    depth, face = render_depth_faces(vertices, faces, camera)   # and the face seen at each pixel
    m = depth_metrics(depth_fit, depth_observed, mask)
"""
from __future__ import annotations

import numpy as np

from model.fit.inputs import Camera


def to_camera(points: np.ndarray, camera: Camera) -> np.ndarray:
    """Our points (N, 3) -> camera coordinates (N, 3) metres (the pose is camera -> ours, rigid)."""
    r, t = camera.pose[:3, :3], camera.pose[:3, 3]
    return (np.asarray(points, np.float64) - t) @ r


def project(points: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column u (N,), row v (N,) in pixels and depth z (N,) metres of our points (N, 3)."""
    pc = to_camera(points, camera)
    fx, fy, cx, cy = camera.intrinsics
    z = pc[:, 2]
    safe = np.where(np.abs(z) > 1e-9, z, 1e-9)
    return fx * pc[:, 0] / safe + cx, fy * pc[:, 1] / safe + cy, z


def render_faces(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) int64: the index of the mesh's (V, 3) ours, (F, 3) nearest face at each pixel, -1
    for background (a z-buffer). Faces with a corner behind the camera are dropped."""
    from model.body.preview import rasterize

    w, h = camera.size
    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    pc = to_camera(v, camera)
    front = np.nonzero((pc[f][:, :, 2] > 1e-3).all(1))[0] if len(f) else np.zeros(0, np.int64)
    if len(front) == 0:
        return -np.ones((h, w), np.int64)
    fx, fy, cx, cy = camera.intrinsics
    z = np.where(pc[:, 2] > 1e-3, pc[:, 2], 1e-3)
    u, vv = fx * pc[:, 0] / z + cx, fy * pc[:, 1] / z + cy
    face = rasterize(u + 0.5, vv + 0.5, pc[:, 2], f[front], h, w)  # the rasteriser's pixel centres are at +0.5
    return np.where(face >= 0, front[np.maximum(face, 0)], -1)


def render_depth(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) metres along the view of the nearest surface of a mesh (V, 3) ours, (F, 3), 0 where
    the image shows background (`render_depth_faces`)."""
    return render_depth_faces(vertices, faces, camera)[0]


def render_depth_faces(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(depth (H, W) metres, 0 = background; face index (H, W), -1 = background) of a mesh: one
    rasterisation (`render_faces`), then each pixel's ray intersected with its face's plane, so
    the depth is exact, not interpolated in screen space."""
    w, h = camera.size
    depth = np.zeros((h, w))
    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    face = render_faces(v, f, camera)
    if len(f) == 0:
        return depth, face
    pc = to_camera(v, camera)
    fx, fy, cx, cy = camera.intrinsics
    rows, cols = np.nonzero(face >= 0)
    ray = np.stack([(cols - cx) / fx, (rows - cy) / fy, np.ones(len(rows))], 1)
    tri = pc[f[face[rows, cols]]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    denom = np.einsum("nc,nc->n", n, ray)
    z = np.einsum("nc,nc->n", n, tri[:, 0]) / np.where(np.abs(denom) > 1e-12, denom, 1e-12)
    # a face seen edge-on can put its plane's hit far off; clamp to the face's own depth range
    z = np.clip(z, tri[:, :, 2].min(1), tri[:, :, 2].max(1))
    depth[rows, cols] = z
    return depth, face


def depth_metrics(fitted: np.ndarray, observed: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """The depth fit's image metrics: fitted and observed depth (H, W) metres (0 = none), mask
    (H, W) bool (the person's pixels of the input).

    silhouette_iou: |mask & fit| / |mask | fit|; depth_error_cm: the mean |fitted - observed|
    over the mask's pixels the fit covers (cm); its median; mask_covered: the share of the mask
    the fit covers (the rest counts against the IoU, not the depth error)."""
    fit = fitted > 0
    both = mask & fit & (observed > 0)
    union = int((mask | fit).sum())
    err = np.abs(fitted[both] - observed[both]) * 100.0
    return {"silhouette_iou": float((mask & fit).sum() / union) if union else 0.0,
            "depth_error_cm": float(err.mean()) if len(err) else float("nan"),
            "depth_error_median_cm": float(np.median(err)) if len(err) else float("nan"),
            "mask_covered": float(both.sum() / max(int(mask.sum()), 1))}
