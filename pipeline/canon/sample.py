"""One call per DressUp sample: weights, reverse LBS of every pose, alignment to the mean body and
shape removal, with the quality figures and gate a stage stores.

    out = canonicalise_sample(body, garment, posed_garments, transforms, mean, CanonConfig())
    out.weights.weights, out.canonical[p], out.metrics[p], out.aligned, out.mean_shape
    if out.failures: raise Rejected("; ".join(out.failures), out.summary())
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from pipeline.bodies.artifact import RestBody as Body  # a body at rest, as the bodies stage gives it

from .align import SampleAlignment, alignment_to_mean
from .config import CanonConfig
from .shape_transfer import ShapeTransfer, transfer_to_mean
from .unpose import CanonMetrics, canonicalise, unpose_points
from .weights import TransferredWeights, lift_leg_weights, transfer_weights


@dataclass
class Garment:
    """A garment draped at rest on its body: vertices (N, 3), faces (F, 3), seams (S, 2) stitched
    vertex pairs if the panels are not welded (else None)."""

    vertices: np.ndarray
    faces: np.ndarray
    seams: np.ndarray | None = None


@dataclass
class CanonSample:
    """weights: the garment's skinning weights; canonical (P, N, 3) each posed garment unposed;
    metrics: per pose; alignment: to the mean body; aligned: the canonical garment and body
    vertices in the aligned frame ({"garment", "body", "canonical" (P, N, 3)}); mean_shape:
    the aligned garment transferred to the mean body; failures: quality-gate reasons."""

    weights: TransferredWeights
    canonical: np.ndarray
    metrics: list[CanonMetrics]
    alignment: SampleAlignment
    aligned: dict[str, np.ndarray]
    mean_shape: ShapeTransfer
    failures: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        worst = max(self.metrics, key=lambda m: m.round_trip_max).to_dict() if self.metrics else {}
        return {"weights": self.weights.metrics(), "alignment_rms_m": self.alignment.landmark_rms,
                "worst_pose": worst, "mean_shape": self.mean_shape.metrics, "failures": self.failures}


def canonicalise_sample(body: Body, garment: Garment, posed_garments: np.ndarray, transforms: np.ndarray,
                        mean_body: Body, cfg: CanonConfig = CanonConfig(), *, allowed: np.ndarray | None = None,
                        no_legs: np.ndarray | None = None, joint_names: tuple[str, ...] = (),
                        backend: str = "auto") -> CanonSample:
    """Canonicalise one sample.

    Args:
        body: the sample's body at rest; garment: draped on it at rest.
        posed_garments: (P, N, 3) the garment posed (simulated or skinned), one per pose.
        transforms: (P, J, 4, 4) the poses' skinning transforms (BodyOutput.transforms).
        mean_body: the mean body at rest (same topology as body).
        allowed: optional (N, J) bool joints each garment vertex may follow (weights.part_mask).
        no_legs: optional (N,) bool vertices whose leg-chain weights move to the pelvis
            (weights.lift_leg_weights: fabric hanging over both legs); needs joint_names (J,).
    """
    # 1. Weights, transferred at rest; 2. unpose every pose.
    w = transfer_weights(garment.vertices, garment.faces, body.vertices, body.faces, body.weights, cfg.weights,
                         seams=garment.seams, allowed=allowed, backend=backend)
    if no_legs is not None:
        w = dataclasses.replace(w, weights=lift_leg_weights(w.weights, no_legs, joint_names))
    posed = np.asarray(posed_garments, np.float64).reshape(-1, len(garment.vertices), 3)
    canon = [canonicalise(p, garment.faces, w.weights, t, reference=garment.vertices)
             for p, t in zip(posed, np.asarray(transforms, np.float64).reshape(-1, *np.shape(transforms)[-3:]))]
    # 3. Align everything to the mean body; 4. the garment on the mean shape.
    al = alignment_to_mean(body.joints, mean_body.joints)
    aligned = {"garment": al.points(garment.vertices), "body": al.points(body.vertices),
               "canonical": al.points(np.stack([c.vertices for c in canon])) if canon else np.zeros((0, 0, 3))}
    mean_shape = transfer_to_mean(aligned["garment"], garment.faces, aligned["body"], mean_body.vertices,
                                  body.faces, cfg.shape, seams=garment.seams, backend=backend)
    failures = []
    n_faces = len(garment.faces)
    for p, c in enumerate(canon):
        if c.metrics.round_trip_max > cfg.max_round_trip:
            failures.append(f"pose {p}: round trip {c.metrics.round_trip_max:.2e} m > {cfg.max_round_trip:.2e}")
        if c.metrics.flipped_vs_rest > cfg.max_flipped_fraction * n_faces:
            failures.append(f"pose {p}: {c.metrics.flipped_vs_rest} of {n_faces} triangles flipped by unposing")
    return CanonSample(weights=w, canonical=np.stack([c.vertices for c in canon]) if canon else np.zeros((0, 0, 3)),
                       metrics=[c.metrics for c in canon], alignment=al, aligned=aligned, mean_shape=mean_shape,
                       failures=failures)


def unpose_body(posed_vertices: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Reverse LBS of a posed body (V, 3) with its own weights (V, J) and transforms (J, 4, 4)."""
    return unpose_points(posed_vertices, weights, transforms)
