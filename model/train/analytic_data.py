"""Training data with exact, closed-form labels: spheres for identities, spherical shells for
garments, axis scalings for shapes, distance-based skinning weights. Nothing but numpy, so it
runs where Anny, libigl and scipy are missing (the GPU machine) and builds in milliseconds:
data-parallel tests and the scaling benchmark use it. ``model.train.demo_data`` is the real-body
counterpart; there is no pose stage here.

    data = make_analytic_data(AnalyticDataConfig(points=4096))   # a MemoryData

Frames and units as in ``model.train.data`` (metres, Z up); every object sits around the point
(0, 0, 1), about where the mean body's chest is.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.body.spaces import MEAN_REST_JOINTS
from model.train.data import MemoryData

CENTRE = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, kw_only=True)
class AnalyticDataConfig:
    """Sizes of the analytic data."""

    identities: int = 2
    """Identity spheres; sphere k has radius 0.2 + 0.03 k (m)."""
    garments: int = 2
    """Garment shells; shell g has radius 0.3 + 0.03 g (m), an unsigned distance field."""
    shapes: int = 4
    """Random body shapes (beta_s in [0, 1]^6) of the shape stage."""
    points: int = 8192
    """Points per record (the trainer draws its per-sample subsets from these)."""
    seed: int = 0
    """Seed of every random choice here."""


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _around(rng: np.random.Generator, radius: float, n: int) -> np.ndarray:
    """(n, 3) points: 3/4 within +-5 cm of the sphere of `radius`, 1/4 uniform in a 1.2 m cube."""
    near = n * 3 // 4
    d = _unit(rng.standard_normal((near, 3)))
    x = CENTRE + d * (radius + rng.normal(0.0, 0.05, (near, 1)))
    return np.concatenate([x, CENTRE + rng.uniform(-0.6, 0.6, (n - near, 3))])


def sphere_record(rng: np.random.Generator, index: int, radius: float, n: int) -> dict[str, np.ndarray]:
    """Identity record: SDF |x - c| - r (negative inside) and its gradient, the radial unit vector."""
    x = _around(rng, radius, n)
    r = x - CENTRE
    return {"object": np.int64(index), "points": x.astype(np.float32),
            "sdf": (np.linalg.norm(r, axis=-1) - radius).astype(np.float32),
            "normals": _unit(r).astype(np.float32)}


def shell_record(rng: np.random.Generator, index: int, identity: int, radius: float, n: int) -> dict[str, np.ndarray]:
    """Garment record: UDF ||x - c| - R| clipped at 0.1 m, gradient = unit vector away from the
    closest shell point."""
    x = _around(rng, radius, n)
    r = x - CENTRE
    signed = np.linalg.norm(r, axis=-1) - radius
    return {"object": np.int64(index), "identity": np.int64(identity), "points": x.astype(np.float32),
            "udf": np.minimum(np.abs(signed), 0.1).astype(np.float32),
            "grad": (np.sign(signed)[:, None] * _unit(r)).astype(np.float32)}


def shape_record(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Shape record: mean-shape points and the same points scaled per axis by the shape (height
    beta_s[4] scales z by 0.8-1.2 about the feet, weight beta_s[3] scales x and y by 0.8-1.2)."""
    beta = rng.uniform(0.0, 1.0, 6)
    x = rng.uniform([-0.4, -0.2, 0.0], [0.4, 0.2, 1.8], (n, 3))
    scale = np.array([0.8 + 0.4 * beta[3], 0.8 + 0.4 * beta[3], 0.8 + 0.4 * beta[4]])
    return {"points_mean": x.astype(np.float32), "points_shaped": (x * scale).astype(np.float32),
            "beta_s": beta.astype(np.float32)}


def skinning_record(rng: np.random.Generator, n: int, width: float = 0.1) -> dict[str, np.ndarray]:
    """Skinning record: weights = softmax over the 20 pose joints of -|x - J|^2 / (2 width^2)."""
    x = rng.uniform([-0.5, -0.2, 0.0], [0.5, 0.2, 1.8], (n, 3))
    logits = -((x[:, None, :] - MEAN_REST_JOINTS[None]) ** 2).sum(-1) / (2 * width ** 2)
    w = np.exp(logits - logits.max(-1, keepdims=True))
    return {"points": x.astype(np.float32), "weights": (w / w.sum(-1, keepdims=True)).astype(np.float32)}


def make_analytic_data(cfg: AnalyticDataConfig = AnalyticDataConfig()) -> MemoryData:
    """A MemoryData with identity, clothing, shape and skinning records (see the module docstring)."""
    rng = np.random.default_rng(cfg.seed)
    n = cfg.points
    records = {
        "identity": [sphere_record(rng, k, 0.2 + 0.03 * k, n) for k in range(cfg.identities)],
        "clothing": [shell_record(rng, g, g % cfg.identities, 0.3 + 0.03 * g, n) for g in range(cfg.garments)],
        "shape": [shape_record(rng, n) for _ in range(cfg.shapes)],
        "skinning": [skinning_record(rng, n)],
    }
    return MemoryData([f"sphere{k}" for k in range(cfg.identities)], [f"shell{g}" for g in range(cfg.garments)],
                      records)
