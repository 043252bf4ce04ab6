"""Skinning weights: Anny's per-bone weights folded onto the pose joints, and weights for
arbitrary points near the body (garment vertices, SDF samples).

Mapping of Anny's 104 bones to our joints (``BodyData.bone_to_joint``): each bone follows its
nearest ancestor-or-self among the pose joints' bones (``spaces.JOINT_ANNY_BONES``), e.g.
spine05 -> pelvis, spine03 -> spine1, neck02/neck03 -> neck, eye.L -> head, shoulder01.L ->
left_clavicle, upperarm02.L -> left_shoulder, lowerarm02.L -> left_elbow, fingers -> wrist,
upperleg02.L -> left_hip, lowerleg02.L -> left_knee, toes -> ankle. Because those bones never
rotate relative to their parent, the folded weights skin exactly like Anny's full rig.
"""
from __future__ import annotations

import numpy as np

from model.body import mesh


def fold_bone_weights(bone_weights: np.ndarray, bone_to_joint: np.ndarray,
                      n_joints: int) -> np.ndarray:
    """Joint weights (V, J) from dense bone weights (V, NB) and the bone -> joint map (NB,)."""
    bone_weights = np.asarray(bone_weights)
    out = np.zeros((bone_weights.shape[0], n_joints), dtype=bone_weights.dtype)
    np.add.at(out.T, np.asarray(bone_to_joint), bone_weights.T)
    return out


def point_skin_weights(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                       weights: np.ndarray, k: int = 8, chunk: int = 4096) -> np.ndarray:
    """Skinning weights of points near a surface: the barycentric interpolation of the vertex
    weights at each point's closest surface point.

    Args:
        points: (N, 3) query points (m), in the same pose as ``vertices`` (usually the rest pose).
        vertices: (V, 3) body vertices; faces: (F, 3) triangles.
        weights: (V, J) vertex skinning weights (rows sum to 1).
        k: nearest vertices whose triangles are searched (see mesh.closest_points).
    Returns:
        (N, J) float64 weights, rows summing to 1 (convex combinations of vertex rows).
    """
    face, bary, _ = mesh.closest_points(points, vertices, faces, k=k, chunk=chunk)
    corners = np.asarray(faces, dtype=np.int64)[face]  # (N, 3)
    w = np.asarray(weights, dtype=np.float64)
    return np.einsum("nc,ncj->nj", bary, w[corners])
