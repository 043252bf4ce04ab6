"""Surface-reconstruction metrics of an extracted mesh against a reference surface given as
points with normals (the held-out records of a shard dataset carry no meshes, only samples).

    m = surface_metrics(vertices, faces, ref_points, ref_normals)
    m["chamfer_cm"], m["f_score"], m["largest_component"]

Distances are in centimetres (the field's habit for reconstruction tables); normals are compared
unsigned (|cos|), since an extracted open garment has no consistent orientation.
"""
from __future__ import annotations

import numpy as np

from core.mesh import connected_components, face_normals, sample_surface, surface_points

#: F-score distance threshold (m): 1 cm, the paper's and DrapeNet's reporting habit.
F_THRESHOLD = 0.01


def _tree(points: np.ndarray):
    from scipy.spatial import cKDTree  # scipy only here: the metrics run where the data is, on a CPU

    return cKDTree(np.asarray(points, np.float64))


def nearest(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point of a (N, 3): the distance (N,) to its nearest point of b (M, 3) and that
    point's index (N,)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros(len(a)), np.zeros(len(a), np.int64)
    d, i = _tree(b).query(np.asarray(a, np.float64))
    return d, i.astype(np.int64)


def local_frames(points: np.ndarray, k: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (N, 3) (least-variance axis of each point's k nearest neighbours, itself
    included) and local spacings (N,) (the distance to the k-th neighbour) of a point set."""
    p = np.asarray(points, np.float64)
    d, i = _tree(p).query(p, k=min(k, len(p)))
    d, i = d.reshape(len(p), -1), i.reshape(len(p), -1)
    nb = p[i]  # (N, k, 3)
    centred = nb - nb.mean(1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))  # ascending eigenvalues
    return vecs[:, :, 0], d[:, -1]


def distance_to_surface(query: np.ndarray, ref: np.ndarray, ref_normals: np.ndarray, spacing: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N,) from each query (N, 3) to a surface known by samples ref (M, 3) with unit
    normals (M, 3) and spacings (M,), and the nearest sample's index (N,): the distance to the
    nearest sample's tangent plane where the query lies over it (lateral offset below the
    sample's spacing), else to the sample itself. Point-to-point alone would charge a perfect
    reconstruction about half the sample spacing (~0.9 cm on 5,000 points of a body)."""
    d, i = nearest(query, ref)
    offset = np.asarray(query, np.float64) - ref[i]
    normal_part = np.abs((offset * ref_normals[i]).sum(1))
    lateral = np.sqrt(np.maximum(d ** 2 - normal_part ** 2, 0.0))
    return np.where(lateral < spacing[i], normal_part, d), i


def largest_component_share(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Share (0-1) of the mesh's area in its largest connected component (1 for one piece; an
    extraction that fell apart into patches scores low whatever its chamfer)."""
    if len(faces) == 0:
        return 0.0
    _, area = face_normals(vertices, faces)
    label = connected_components(faces, len(vertices))[np.asarray(faces)[:, 0]]
    per = np.bincount(label, weights=area)
    return float(per.max() / max(per.sum(), 1e-30))


def surface_metrics(vertices: np.ndarray, faces: np.ndarray, ref_points: np.ndarray,
                    ref_normals: np.ndarray | None = None, n: int = 20000, threshold: float = F_THRESHOLD,
                    seed: int = 0, ref_frames: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """Compare a mesh (vertices (V, 3) m, faces (F, 3)) with reference surface points (M, 3) m
    and, optionally, their unit normals (M, 3).

    Returns: chamfer_cm (mean of both directions), pred_to_ref_cm (accuracy: mesh samples to the
    reference surface, `distance_to_surface`), ref_to_pred_cm (completeness: reference points to
    the mesh, the same way over its samples and face normals), normal_consistency (mean |cos|
    between each sample's normal and its nearest counterpart's, both directions), f_score at
    `threshold` with its precision and recall, largest_component (area share) and area_m2.
    Without reference normals they are estimated from the points' neighbourhoods
    (`local_frames`); ref_frames: that `local_frames(ref_points)`, when the caller measures several
    meshes against one reference. An empty mesh scores chamfer inf and F 0.
    """
    ref_points = np.asarray(ref_points, np.float64)
    if len(faces) == 0 or len(ref_points) == 0:
        return {"chamfer_cm": float("inf"), "pred_to_ref_cm": float("inf"), "ref_to_pred_cm": float("inf"),
                "normal_consistency": 0.0, "f_score": 0.0, "precision": 0.0, "recall": 0.0,
                "largest_component": 0.0, "area_m2": 0.0}
    rng = np.random.default_rng(seed)
    normals, area = face_normals(vertices, faces)
    face, bary = sample_surface(vertices, faces, n, rng)
    pred = surface_points(vertices, faces, face, bary)
    pred_n = normals[face]
    estimated, spacing = local_frames(ref_points) if ref_frames is None else ref_frames
    ref_normals = estimated if ref_normals is None else np.asarray(ref_normals, np.float64)
    d_pr, i_pr = distance_to_surface(pred, ref_points, ref_normals, spacing)
    d_rp, i_rp = distance_to_surface(ref_points, pred, pred_n, local_frames(pred)[1])
    precision = float((d_pr < threshold).mean())
    recall = float((d_rp < threshold).mean())
    cos_pr = np.abs((pred_n * ref_normals[i_pr]).sum(1))
    cos_rp = np.abs((ref_normals * pred_n[i_rp]).sum(1))
    nc = float(0.5 * (cos_pr.mean() + cos_rp.mean()))
    return {"chamfer_cm": float(50.0 * (d_pr.mean() + d_rp.mean())), "pred_to_ref_cm": float(100.0 * d_pr.mean()),
            "ref_to_pred_cm": float(100.0 * d_rp.mean()), "normal_consistency": nc,
            "f_score": 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall),
            "precision": precision, "recall": recall,
            "largest_component": largest_component_share(vertices, faces), "area_m2": float(area.sum())}


def mesh_samples(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A reference surface from a mesh: n area samples (n, 3) and their face normals (n, 3)."""
    face, bary = sample_surface(vertices, faces, n, np.random.default_rng(seed))
    return surface_points(vertices, faces, face, bary), face_normals(vertices, faces)[0][face]


def surface_from_distance_samples(points: np.ndarray, distance: np.ndarray, gradient: np.ndarray,
                                  below: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference surface points (K, 3) and normals (K, 3) from exact distance samples: each query
    with |distance| < `below` (m) moved to its closest surface point, p - d * grad (exact for an
    SDF or UDF sample whose gradient is the unit vector from the closest point; the shards store
    exactly that). The normals are the gradients (the surface normal where the closest point lies
    inside a face)."""
    points, distance, gradient = (np.asarray(a, np.float64) for a in (points, distance, gradient))
    keep = np.abs(distance) < below
    return points[keep] - distance[keep, None] * gradient[keep], gradient[keep]
