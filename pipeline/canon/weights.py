"""Garment skinning weights by robust transfer from the body (after Abdrashitov et al. 2023,
"Robust skin weights transfer via weight inpainting"), and the naive baselines.

1. Match: every garment vertex takes the weights of its closest body surface point
   (barycentric interpolation of the body's vertex weights) if it is close enough
   (< max_distance, scaled with the body's height) and the normals agree (angle below
   max_angle_deg; garment normals may point either way, so |cos| is used), and, where a part mask
   is given (e.g. from the pattern: sleeve panels may follow only their arm), the body point's
   weights lie mostly on the joints allowed for that vertex.
2. Inpaint: the other vertices get a harmonic (or biharmonic) interpolation over the garment
   mesh with the matched ones as Dirichlet constraints (cotangent or uniform Laplacian). A
   garment component without any match falls back to its closest-point weights. Unwelded panels
   with seam pairs are solved welded (each sewn pair one vertex, at their midpoint), so both
   sides of a seam get the same weights.
3. Clean: negatives clipped, rows renormalised to sum to 1.
Why: nearest copying binds a skirt hem between the legs to one leg and a sleeve's underside to
the torso; the normal test rejects those matches and the inpainting blends across the gap.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from core import mesh as cmesh

from . import meshops
from .config import WeightTransferConfig


@dataclass
class TransferredWeights:
    """weights (N, J) float64, rows summing to 1; matched (N,) bool copied from the body;
    fallback (N,) bool closest-point copies in components without any match; distance (N,)
    garment-to-body distance (m); cos (N,) |cos| of the normal angle."""

    weights: np.ndarray
    matched: np.ndarray
    fallback: np.ndarray
    distance: np.ndarray
    cos: np.ndarray

    def metrics(self) -> dict[str, float]:
        return {"vertices": int(len(self.weights)), "matched_fraction": float(self.matched.mean()),
                "fallback_vertices": int(self.fallback.sum()),
                "max_distance_m": float(self.distance.max()) if len(self.distance) else 0.0}


#: Joints a panel placed on a limb may follow (pattern Placement.frame -> joint names); other
#: frames (body, torso) may follow any joint.
LIMB_JOINTS = {
    "arm_l": ("left_clavicle", "left_shoulder", "left_elbow", "left_wrist"),
    "arm_r": ("right_clavicle", "right_shoulder", "right_elbow", "right_wrist"),
    "leg_l": ("pelvis", "left_hip", "left_knee", "left_ankle"),
    "leg_r": ("pelvis", "right_hip", "right_knee", "right_ankle"),
}


LEG_CHAINS = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")


def lift_leg_weights(weights: np.ndarray, lift: np.ndarray, joint_names) -> np.ndarray:
    """weights (N, J) with the leg chains' share of the vertices where `lift` (N,) bool is set
    moved onto the pelvis (rows still sum to 1).

    Why: fabric that hangs over both legs (a skirt, a dress, a long top's hem) is carried by
    neither thigh. With the thighs' weights copied from the body, unposing a walk tears the
    fabric between the legs apart (measured on the demo's A-line skirt: edges 0.21-2.37x their
    rest length, 1.5% of its triangles flipped; a dress: 1.8%); following the pelvis, none flip
    and the legs' push on the cloth stays in the pose offsets, where the pose space learns it."""
    names = list(joint_names)
    w = np.array(weights, np.float64)
    legs = [names.index(j) for j in LEG_CHAINS if j in names]
    if "pelvis" not in names or not legs:
        return w
    rows = np.flatnonzero(np.asarray(lift, bool))
    w[rows, names.index("pelvis")] += w[np.ix_(rows, legs)].sum(1)
    w[np.ix_(rows, legs)] = 0.0
    return w


def part_mask(panel_frames, panel_id: np.ndarray, joint_names) -> np.ndarray:
    """(N, J) bool joints each garment vertex may follow, from its panel's placement frame
    (`panel_frames[k]` for panel k, e.g. [p.placement.frame for p in pattern.panels]) and the
    per-vertex panel_id (N,): limb panels their limb's chain, everything else every joint."""
    names = list(joint_names)
    table = np.ones((len(panel_frames), len(names)), bool)
    for k, frame in enumerate(panel_frames):
        if frame in LIMB_JOINTS:
            table[k] = np.isin(names, LIMB_JOINTS[frame])
    return table[np.asarray(panel_id, np.int64)]


def nearest_vertex_weights(points: np.ndarray, body_vertices: np.ndarray, body_weights: np.ndarray) -> np.ndarray:
    """Baseline: each point copies the weights (N, J) of its nearest body vertex."""
    from scipy.spatial import cKDTree

    _, idx = cKDTree(np.asarray(body_vertices, np.float64)).query(np.asarray(points, np.float64))
    return np.asarray(body_weights, np.float64)[idx]


def _closest_body(points, body_vertices, body_faces, body_weights, backend: str):
    """Closest body points of points (N, 3): weights (N, J), unit smooth normals (N, 3), distance (N,)."""
    from pipeline.fields.query import MeshQuery

    q = MeshQuery(body_vertices, body_faces, backend=backend)
    c = q.closest(points)
    face, bary = c.face.numpy(), c.bary.numpy()
    corners = np.asarray(body_faces, np.int64)[face]
    w = np.einsum("nc,ncj->nj", bary, np.asarray(body_weights, np.float64)[corners])
    vn = cmesh.vertex_normals(body_vertices, body_faces)
    n = np.einsum("nc,ncd->nd", bary, vn[corners])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return w, n, c.distance.numpy()


def closest_point_weights(points, body_vertices, body_faces, body_weights, backend: str = "auto") -> np.ndarray:
    """Baseline: the barycentric body weights (N, J) at each point's closest body surface point."""
    return _closest_body(points, body_vertices, body_faces, body_weights, backend)[0]


def _laplacian(vertices, faces, cfg: WeightTransferConfig) -> sp.csr_matrix:
    """Positive semi-definite (N, N) Laplacian L = D - W of the garment."""
    import igl

    n = len(vertices)
    if cfg.laplacian == "cotangent":
        # igl's cotmatrix is negative semi-definite; negate it.
        lap = -igl.cotmatrix(np.asarray(vertices, np.float64), np.asarray(faces, np.int64)).tocsr()
        lap.data[~np.isfinite(lap.data)] = 0.0  # degenerate (zero-area) triangles
        off = -lap.copy()
        off.setdiag(0)
        off.eliminate_zeros()
    else:
        off = meshops.adjacency(n, cmesh.edges(faces))
    deg = np.asarray(off.sum(1)).reshape(-1)
    return (sp.diags(deg) - off).tocsr()


def _inpaint(lap: sp.csr_matrix, known: np.ndarray, values: np.ndarray, order: int) -> np.ndarray:
    """Solve Q x_u = -Q_uk x_k (Q = L or L^2) for the unknown rows; values (N, J), known (N,) bool."""
    q = lap if order == 1 else (lap @ lap).tocsr()
    unknown = np.nonzero(~known)[0]
    if len(unknown) == 0:
        return values
    k = np.nonzero(known)[0]
    q_uu = q[unknown][:, unknown].tocsc()
    rhs = -(q[unknown][:, k] @ values[k])
    out = values.copy()
    out[unknown] = spla.splu(q_uu).solve(np.asarray(rhs))
    return out


def transfer_weights(garment_vertices: np.ndarray, garment_faces: np.ndarray, body_vertices: np.ndarray,
                     body_faces: np.ndarray, body_weights: np.ndarray,
                     cfg: WeightTransferConfig = WeightTransferConfig(), *, seams: np.ndarray | None = None,
                     allowed: np.ndarray | None = None, backend: str = "auto") -> TransferredWeights:
    """Robust skinning weights of a garment on a body, both in the same pose (usually rest).

    Args:
        garment_vertices (N, 3), garment_faces (F, 3): the garment (m).
        body_vertices (V, 3), body_faces (Fb, 3): the body (closed skin shell).
        body_weights (V, J): the body's vertex weights.
        seams: optional (S, 2) garment vertex pairs sewn together (unwelded panels).
        allowed: optional (N, J) bool part mask (see `part_mask`).
        backend: closest-point backend (pipeline.fields.query).
    """
    if seams is not None and len(seams):
        wv, wf, old_to_new, _ = cmesh.weld(garment_vertices, garment_faces, seams)
        mask = None
        if allowed is not None:  # a welded vertex may follow what all its sides may
            mask = np.ones((len(wv), np.shape(allowed)[1]), bool)
            np.logical_and.at(mask, old_to_new, np.asarray(allowed, bool))
        out = transfer_weights(wv, wf, body_vertices, body_faces, body_weights, cfg, allowed=mask, backend=backend)
        return TransferredWeights(*(getattr(out, k)[old_to_new] for k in
                                    ("weights", "matched", "fallback", "distance", "cos")))
    gv = np.asarray(garment_vertices, np.float64)
    gf = np.asarray(garment_faces, np.int64)
    bv = np.asarray(body_vertices, np.float64)
    # 1. Closest body points and the match test.
    w_body, n_body, dist = _closest_body(gv, bv, body_faces, body_weights, backend)
    cos = np.abs((cmesh.vertex_normals(gv, gf) * n_body).sum(1))
    height = float(np.ptp(bv[:, 2]))
    limit = cfg.max_distance * (height / cfg.reference_height if cfg.reference_height > 0 else 1.0)
    matched = (dist < limit) & (cos >= np.cos(np.radians(cfg.max_angle_deg)))
    if allowed is not None:
        matched &= (w_body * np.asarray(allowed, bool)).sum(1) >= cfg.min_allowed_weight
    # 2. Components without a match (and vertices in no triangle) copy their closest point.
    edge_list = cmesh.edges(gf)
    comp = meshops.components(len(gv), edge_list)
    has_match = np.bincount(comp, weights=matched.astype(float), minlength=comp.max() + 1) > 0
    fallback = ~has_match[comp]
    known = matched | fallback
    values = np.where(known[:, None], w_body, 0.0)
    # 3. Harmonic / biharmonic inpainting of the rest, then clean the rows.
    weights = _inpaint(_laplacian(gv, gf, cfg), known, values, cfg.order)
    weights = np.clip(weights, 0.0, None)
    total = weights.sum(1, keepdims=True)
    weights = np.where(total > 1e-12, weights / np.maximum(total, 1e-300), w_body)
    return TransferredWeights(weights=weights, matched=matched, fallback=fallback & ~matched,
                              distance=dist, cos=cos)
