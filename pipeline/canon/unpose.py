"""Reverse LBS: posed garments (and bodies) back to the canonical pose with their weights, and the
quality of the result.

Everything in float64. With the weights the garment was posed with, unposing is exact (each
point's blended affine map is inverted); for a simulated garment the round trip (re-posing the
canonicalised garment) still reproduces the posed mesh, and the interesting figures are the
flipped triangles and the edge-length distortion of the canonical result.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from core import mesh as cmesh
from model.body import lbs


def _t(x) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x) if not isinstance(x, torch.Tensor) else x.detach().cpu(),
                           dtype=torch.float64)


def pose_points(rest: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """LBS: posed points (N, 3) of rest points (N, 3) with weights (N, J) and transforms (J, 4, 4)."""
    return lbs.lbs(_t(rest)[None], _t(weights), _t(transforms)[None])[0].numpy()


def unpose_points(posed: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Inverse LBS: rest points (N, 3) of posed points (N, 3) with weights (N, J), transforms
    (J, 4, 4) rest -> posed (BodyOutput.transforms[b])."""
    return lbs.inverse_lbs(_t(posed)[None], _t(weights), _t(transforms)[None])[0].numpy()


def blended_linear(weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Per-point blended 3x3 linear parts (N, 3, 3) of the skinning maps."""
    return np.einsum("nj,jrc->nrc", np.asarray(weights, np.float64), np.asarray(transforms, np.float64)[:, :3, :3])


@dataclass
class CanonMetrics:
    """Quality of one canonicalisation. Lengths in metres.

    round_trip_mean/max: |LBS(unposed) - posed| over vertices; flipped_vs_rest: triangles whose
    canonical normal opposes the posed normal mapped back by the inverse skinning (M^T n_p, M the
    blended linear map at the centroid: a triangle turned inside out by the unposing);
    flipped_vs_reference: triangles whose normal opposes the canonical reference's (e.g. the
    garment draped at rest), -1 without a reference; edge_ratio_*: canonical / posed edge
    lengths (1 = no stretch), and vs the reference where given."""

    round_trip_mean: float
    round_trip_max: float
    flipped_vs_rest: int
    flipped_vs_reference: int
    edge_ratio_min: float
    edge_ratio_max: float
    edge_ratio_mean: float
    edge_ratio_p01: float
    edge_ratio_p99: float
    edge_ratio_ref_min: float = float("nan")
    edge_ratio_ref_max: float = float("nan")

    def to_dict(self) -> dict[str, float]:
        # 6 significant digits: round-trip errors are ~1e-16 m and must not print as 0.
        return {k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def _edge_lengths(vertices: np.ndarray, edge_list: np.ndarray) -> np.ndarray:
    return np.linalg.norm(vertices[edge_list[:, 0]] - vertices[edge_list[:, 1]], axis=1)


def canon_metrics(canonical: np.ndarray, posed: np.ndarray, faces: np.ndarray, weights: np.ndarray,
                  transforms: np.ndarray, reference: np.ndarray | None = None) -> CanonMetrics:
    """Metrics of a canonicalised mesh (N, 3) against its posed source (N, 3); see CanonMetrics."""
    f = np.asarray(faces, np.int64)
    err = np.linalg.norm(pose_points(canonical, weights, transforms) - posed, axis=1)
    # Flips vs rest: the expected canonical normal is M^T n_posed (normals map by M^-T).
    n_c, _ = cmesh.face_normals(canonical, f)
    n_p, _ = cmesh.face_normals(posed, f)
    m = blended_linear(np.asarray(weights)[f].mean(1), transforms)
    expected = np.einsum("frc,fr->fc", m, n_p)
    flipped_rest = int(((n_c * expected).sum(1) < 0).sum())
    flipped_ref = -1
    e = cmesh.edges(f)
    ratio = _edge_lengths(canonical, e) / np.maximum(_edge_lengths(posed, e), 1e-12)
    extra = {}
    if reference is not None:
        n_r, _ = cmesh.face_normals(reference, f)
        flipped_ref = int(((n_c * n_r).sum(1) < 0).sum())
        ref_ratio = _edge_lengths(canonical, e) / np.maximum(_edge_lengths(reference, e), 1e-12)
        extra = {"edge_ratio_ref_min": float(ref_ratio.min()), "edge_ratio_ref_max": float(ref_ratio.max())}
    return CanonMetrics(round_trip_mean=float(err.mean()), round_trip_max=float(err.max()),
                        flipped_vs_rest=flipped_rest, flipped_vs_reference=flipped_ref,
                        edge_ratio_min=float(ratio.min()), edge_ratio_max=float(ratio.max()),
                        edge_ratio_mean=float(ratio.mean()), edge_ratio_p01=float(np.percentile(ratio, 1)),
                        edge_ratio_p99=float(np.percentile(ratio, 99)), **extra)


@dataclass
class Canonicalised:
    """vertices (N, 3) float64 canonical (rest-pose) mesh; metrics: its quality."""

    vertices: np.ndarray
    metrics: CanonMetrics


def canonicalise(posed_vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray, transforms: np.ndarray,
                 reference: np.ndarray | None = None) -> Canonicalised:
    """Reverse-LBS a posed mesh (N, 3) to the canonical pose with its weights (N, J) and the pose's
    skinning transforms (J, 4, 4); metrics against the posed mesh (and the canonical reference
    (N, 3), e.g. the garment draped at rest, if given)."""
    posed = np.asarray(posed_vertices, np.float64)
    rest = unpose_points(posed, weights, transforms)
    return Canonicalised(vertices=rest, metrics=canon_metrics(rest, posed, faces, weights, transforms, reference))
