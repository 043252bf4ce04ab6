"""Distance fields and training samples: signed distance to bodies, unsigned distance (with
gradients) to garments, sample mixes, and the per-sample point sets the shards store.

Modules (one job each): ``trigeom`` (torch triangle geometry: closest points, pseudonormals,
frames, surface sampling), ``query`` (``MeshQuery``: closest points / winding numbers with the
structures built once; warp (CPU threads or CUDA) or igl backends), ``warp_kernels`` (the warp
kernels; imported only by the warp backend), ``sdf`` (``SignedDistanceField``, sign by
pseudonormal + winding number near self-intersections), ``udf`` (``UnsignedDistanceField``),
``mixes`` (``SdfMix``, ``UdfMix``, query points), ``samples`` (identity SDF, clothing UDF, shape
pairs, skinning and pose samples as shard records).

Typical use (a DAG stage):
    rec = identity_sdf_samples(mean_identity_v, shell_faces, rng, SdfMix())
    rec = clothing_udf_samples(mean_garment_v, garment_f, rng, UdfMix())
"""
from .mixes import UNIFORM, QueryPoints, SdfMix, UdfMix, mix_points
from .query import Closest, MeshQuery
from .samples import (PoseSampleConfig, ShapePairConfig, SkinningSampleConfig, clothing_udf_samples,
                      identity_sdf_samples, pose_samples, shape_pairs, skinning_samples)
from .sdf import SdfResult, SignConfig, SignedDistanceField, signed_distance
from .udf import UdfResult, UnsignedDistanceField

__all__ = [
    "Closest", "MeshQuery", "PoseSampleConfig", "QueryPoints", "SdfMix", "SdfResult", "ShapePairConfig",
    "SignConfig", "SignedDistanceField", "SkinningSampleConfig", "UNIFORM", "UdfMix", "UdfResult",
    "UnsignedDistanceField", "clothing_udf_samples", "identity_sdf_samples", "mix_points", "pose_samples",
    "shape_pairs", "signed_distance", "skinning_samples",
]
