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
from .align import SampleAlignment, alignment_to_mean
from .sample import Body, CanonConfig, CanonSample, Garment, canonicalise_sample, unpose_body
from .shape_transfer import ShapeTransfer, ShapeTransferConfig, SurfaceBinding, bind, transfer_to_mean, unbind
from .unpose import CanonMetrics, Canonicalised, canon_metrics, canonicalise, pose_points, unpose_points
from .weights import (TransferredWeights, WeightTransferConfig, closest_point_weights, nearest_vertex_weights,
                      transfer_weights)

__all__ = [
    "Body", "CanonConfig", "CanonMetrics", "CanonSample", "Canonicalised", "Garment", "SampleAlignment",
    "ShapeTransfer", "ShapeTransferConfig", "SurfaceBinding", "TransferredWeights", "WeightTransferConfig",
    "alignment_to_mean", "bind", "canon_metrics", "canonicalise", "canonicalise_sample", "closest_point_weights",
    "nearest_vertex_weights", "pose_points", "transfer_to_mean", "transfer_weights", "unbind", "unpose_body",
    "unpose_points",
]
