"""Settings of canonicalisation (weight transfer, shape transfer, the sample's quality gate):
plain dataclasses, importable without numpy's heavy neighbours (scipy, torch), so a workflow loads
and keys the canon stage without them."""
from __future__ import annotations

import dataclasses
from typing import Literal

from core.config import doc_field


@dataclasses.dataclass(frozen=True, kw_only=True)
class WeightTransferConfig:
    """Settings of `transfer_weights`."""

    max_distance: float = doc_field("largest garment-to-body distance (m) of a matched vertex, at the "
                                    "reference height", 0.05)
    reference_height: float = doc_field("body height (m) at which max_distance applies; it scales with the "
                                        "body's height (0: no scaling)", 1.7)
    max_angle_deg: float = doc_field("largest angle between garment and body normals of a matched vertex "
                                     "(|cos| is used: garment normals may be flipped)", 40.0)
    order: int = doc_field("1: harmonic inpainting, 2: biharmonic", 1)
    laplacian: Literal["cotangent", "uniform"] = doc_field("Laplacian of the inpainting", "cotangent")
    min_allowed_weight: float = doc_field("with a part mask: smallest weight sum on the allowed joints of a "
                                          "matched body point", 0.5)

    def __post_init__(self) -> None:
        if self.max_distance <= 0 or not 0 < self.max_angle_deg <= 90 or self.reference_height < 0:
            raise ValueError("need max_distance > 0, 0 < max_angle_deg <= 90 and reference_height >= 0")
        if self.order not in (1, 2) or self.laplacian not in ("cotangent", "uniform"):
            raise ValueError("order must be 1 or 2 and laplacian 'cotangent' or 'uniform'")



@dataclasses.dataclass(frozen=True, kw_only=True)
class ShapeTransferConfig:
    """Settings of `transfer_to_mean`."""

    smoothing_iterations: int = doc_field("Laplacian smoothing steps of the displacement field", 5)
    smoothing_step: float = doc_field("step of each smoothing iteration (0..1)", 0.5)
    min_clearance: float = doc_field("garment vertices nearer the mean body than this (m), or inside, are "
                                     "pushed out to it", 0.002)
    push_iterations: int = doc_field("rounds of the push-out", 3)

    def __post_init__(self) -> None:
        if self.smoothing_iterations < 0 or not 0 <= self.smoothing_step <= 1 or self.min_clearance < 0 \
                or self.push_iterations < 0:
            raise ValueError("need smoothing_iterations >= 0, 0 <= smoothing_step <= 1, min_clearance >= 0 "
                             "and push_iterations >= 0")



@dataclasses.dataclass(frozen=True, kw_only=True)
class CanonConfig:
    """Settings of `canonicalise_sample`."""

    weights: WeightTransferConfig = doc_field("garment weight transfer", default_factory=WeightTransferConfig)
    shape: ShapeTransferConfig = doc_field("transfer to the mean shape", default_factory=ShapeTransferConfig)
    max_round_trip: float = doc_field("largest allowed re-posing error (m) of a canonicalised garment", 1e-4)
    max_flipped_fraction: float = doc_field("largest allowed fraction of triangles flipped by the unposing", 0.01)
