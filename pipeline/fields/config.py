"""Settings of the distance-field samples (query-point mixes, the SDF sign, the per-record counts):
plain dataclasses, importable without torch or warp, so a workflow loads and keys the fields
stage without them."""
from __future__ import annotations

import dataclasses
from typing import Literal

from core.config import doc_field

UNIFORM = 255  # group label of uniform points



BODY_NEAR = 253  # group label of clothing-UDF points near the body skin (UdfMix.body_near_count)



def _check_mix(surface: int, near_counts, near_sigmas, uniform: int, padding: float) -> None:
    if len(near_counts) != len(near_sigmas):
        raise ValueError(f"near_counts {near_counts} and near_sigmas {near_sigmas} must have the same length")
    if len(near_counts) > 250:
        raise ValueError("at most 250 near-surface sigmas")
    if min((surface, uniform, *near_counts)) < 0 or any(s <= 0 for s in near_sigmas) or padding < 0:
        raise ValueError("counts must be >= 0, sigmas > 0 and the padding >= 0")



@dataclasses.dataclass(frozen=True, kw_only=True)
class SdfMix:
    """Query points of identity SDF samples (default 250k: 94% near the surface)."""

    surface_count: int = doc_field("points on the surface (sdf 0)", 0)
    near_counts: tuple[int, ...] = doc_field("near-surface points per sigma", (117_500, 117_500))
    near_sigmas: tuple[float, ...] = doc_field("standard deviation (m) of the isotropic offset per near group",
                                               (0.005, 0.03))
    uniform_count: int = doc_field("points uniform in the padded bounding box", 15_000)
    bbox_padding: float = doc_field("padding (m) of the bounding box around the mesh", 0.1)

    def __post_init__(self) -> None:
        _check_mix(self.surface_count, self.near_counts, self.near_sigmas, self.uniform_count, self.bbox_padding)

    @property
    def total(self) -> int:
        return self.surface_count + sum(self.near_counts) + self.uniform_count



@dataclasses.dataclass(frozen=True, kw_only=True)
class UdfMix:
    """Query points of clothing UDF samples (default: DrapeNet's 750k)."""

    surface_count: int = doc_field("points on the surface (udf 0, gradient = the triangle normal)", 250_000)
    near_counts: tuple[int, ...] = doc_field("near-surface points per sigma", (250_000, 200_000, 25_000))
    near_sigmas: tuple[float, ...] = doc_field("standard deviation (m) of the isotropic offset per near group",
                                               (0.003, 0.01, 0.1))
    uniform_count: int = doc_field("points uniform in the padded bounding box", 25_000)
    bbox_padding: float = doc_field("padding (m) of the bounding box around the mesh", 0.1)
    clip: float = doc_field("unsigned distances are clipped at this value (m)", 0.1)
    body_near_count: int = doc_field(
        "points near the body skin (where other garments lie: without them a shared network lets one "
        "garment's surface leak into another's code); used when the body is given", 0)
    body_near_sigma: float = doc_field("standard deviation (m) of the body-near points' offsets", 0.03)

    def __post_init__(self) -> None:
        _check_mix(self.surface_count, self.near_counts, self.near_sigmas, self.uniform_count, self.bbox_padding)
        if self.clip <= 0:
            raise ValueError(f"clip must be > 0, got {self.clip}")

    @property
    def total(self) -> int:
        return self.surface_count + sum(self.near_counts) + self.uniform_count + self.body_near_count



@dataclasses.dataclass(frozen=True, kw_only=True)
class SignConfig:
    """How the inside/outside sign of a signed distance is decided."""

    method: Literal["hybrid", "pseudonormal", "winding_number"] = doc_field(
        "hybrid: pseudonormal + winding number near self-intersections; or one of the two alone", "hybrid")
    winding_threshold: float = doc_field("winding number above which a point is inside", 0.5)
    winding_accuracy: float = doc_field(
        "Barnes-Hut accuracy (beta) of the fast winding number: 2 is igl's default; 1 is ~3x faster, "
        "off by at most ~0.15 on the Anny body (no sign changed among 200k points)", 1.0)
    probe_offset: float = doc_field("distance (m) of the per-triangle probes from each centroid (hybrid)", 1e-3)
    rings: int = doc_field("rings of neighbouring triangles added around each buried one (hybrid)", 1)

    def __post_init__(self) -> None:
        if self.method not in ("hybrid", "pseudonormal", "winding_number"):
            raise ValueError(f"SignConfig.method must be hybrid, pseudonormal or winding_number, got {self.method!r}")
        if not 0 < self.winding_threshold < 1 or self.probe_offset <= 0 or self.rings < 0 \
                or self.winding_accuracy <= 0:
            raise ValueError("need 0 < winding_threshold < 1, probe_offset > 0, rings >= 0 and winding_accuracy > 0")



@dataclasses.dataclass(frozen=True, kw_only=True)
class ShapePairConfig:
    """Counts of `shape_pairs`."""

    body_surface_count: int = doc_field("points on the body surface", 20_000)
    body_near_count: int = doc_field("points near the body (moved with the local surface frame)", 20_000)
    near_sigma: float = doc_field("standard deviation (m) of the near points' offsets", 0.02)
    garment_surface_count: int = doc_field("points on the garment surface", 20_000)



@dataclasses.dataclass(frozen=True, kw_only=True)
class SkinningSampleConfig:
    """Counts of `skinning_samples`."""

    surface_count: int = doc_field("points on the body surface", 50_000)
    near_counts: tuple[int, ...] = doc_field("points near the body per sigma", (50_000, 50_000))
    near_sigmas: tuple[float, ...] = doc_field("standard deviation (m) of each near group", (0.01, 0.05))
    garment_count: int = doc_field("points on the garment (with its transferred weights)", 20_000)



@dataclasses.dataclass(frozen=True, kw_only=True)
class PoseSampleConfig:
    """Counts of `pose_samples`."""

    body_surface_count: int = doc_field("body surface correspondences", 20_000)
    garment_surface_count: int = doc_field("garment surface correspondences", 20_000)
    query_mix: UdfMix = doc_field("UDF query points around the posed surface", default_factory=lambda: UdfMix(
        surface_count=0, near_counts=(20_000, 20_000, 5_000), near_sigmas=(0.003, 0.01, 0.1), uniform_count=5_000))
    query_surface: Literal["clothed", "garment"] = doc_field(
        "the UDF's surface: the posed body and garment together, or the garment alone", "clothed")
