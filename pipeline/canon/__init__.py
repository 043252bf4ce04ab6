"""Canonicalisation of DressUp samples: garment skinning weights, reverse LBS to the canonical
pose, rigid alignment to the mean body and transfer of garments to the mean shape.

Modules (one job each): ``weights`` (robust weight transfer + the nearest-copy baselines),
``unpose`` (reverse LBS and its quality metrics), ``align`` (a sample's alignment to the mean
body), ``shape_transfer`` (garment from its body's shape to the mean shape, with the surface
binding that is the shape network's correspondence), ``meshops`` (welding, edges, smoothing,
normals), ``sample`` (all of it for one sample, with a quality gate).

numpy/scipy in float64; closest points through ``pipeline.fields.query``; LBS through
``model.body.lbs`` (torch, float64).
"""
from core.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "SampleAlignment": "align", "alignment_to_mean": "align",
    "Body": "sample", "CanonConfig": "config", "CanonSample": "sample", "Garment": "sample",
    "canonicalise_sample": "sample", "unpose_body": "sample",
    "ShapeTransfer": "shape_transfer", "ShapeTransferConfig": "config",
    "SurfaceBinding": "shape_transfer", "bind": "shape_transfer", "transfer_to_mean": "shape_transfer",
    "unbind": "shape_transfer",
    "CanonMetrics": "unpose", "Canonicalised": "unpose", "canon_metrics": "unpose", "canonicalise": "unpose",
    "pose_points": "unpose", "unpose_points": "unpose",
    "TransferredWeights": "weights", "WeightTransferConfig": "config", "closest_point_weights": "weights",
    "nearest_vertex_weights": "weights", "transfer_weights": "weights",
})
