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
from core.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "UNIFORM": "config", "QueryPoints": "mixes", "SdfMix": "config", "UdfMix": "config", "mix_points": "mixes",
    "Closest": "query", "MeshQuery": "query",
    "PoseSampleConfig": "config", "ShapePairConfig": "config", "SkinningSampleConfig": "config",
    "clothing_udf_samples": "samples", "identity_sdf_samples": "samples", "pose_samples": "samples",
    "shape_pairs": "samples", "skinning_samples": "samples",
    "SdfResult": "sdf", "SignConfig": "config", "SignedDistanceField": "sdf", "signed_distance": "sdf",
    "UdfResult": "udf", "UnsignedDistanceField": "udf",
})
