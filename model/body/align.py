"""Rigid alignment of bodies to the mean body (the paper's "data alignment").

Each body is aligned by its arm-root (shoulder) and thigh-root (hip) joints: the rotation r and
translation t (no scale) minimising sum_k |r m_k + t - b_k|^2 over the landmarks (m on the mean
body, b on this body) map the mean body's frame onto the body, so the aligned body is
``v' = r^-1 (v - t)`` and its landmarks match the mean body's in the least-squares sense.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.body.spaces import ALIGNMENT_JOINTS, POSE_JOINTS

LANDMARKS = np.array([POSE_JOINTS.index(n) for n in ALIGNMENT_JOINTS])


def kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid map target ~ r @ source + t (rotation only, no scale, no reflection).

    Args:
        source, target: (..., N, 3) corresponding points, N >= 3 not collinear.
    Returns:
        r (..., 3, 3) and t (..., 3), float64.
    """
    src = np.asarray(source, dtype=np.float64)
    dst = np.asarray(target, dtype=np.float64)
    # 1. Centre both point sets.
    src_c, dst_c = src.mean(-2, keepdims=True), dst.mean(-2, keepdims=True)
    # 2. SVD of the cross-covariance H = sum (s - s_c)(d - d_c)^T.
    h = np.swapaxes(src - src_c, -1, -2) @ (dst - dst_c)
    u, _, vt = np.linalg.svd(h)
    # 3. Flip the least significant axis if needed so that det(r) = +1 (no reflection).
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    fix = np.ones(src.shape[:-2] + (3,))
    fix[..., 2] = d
    r = np.swapaxes(vt, -1, -2) @ (fix[..., :, None] * np.swapaxes(u, -1, -2))
    # 4. Translation from the centroids.
    t = dst_c[..., 0, :] - (r @ src_c[..., 0, :, None])[..., 0]
    return r, t


@dataclass
class Alignment:
    """r (..., 3, 3), t (..., 3): body = r @ mean + t; aligned vertices/joints v' = r^T (v - t)."""

    r: np.ndarray
    t: np.ndarray
    vertices: np.ndarray | None
    joints: np.ndarray


def apply_inverse(r: np.ndarray, t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """v' = r^-1 (v - t) for points (..., N, 3) (r orthonormal, so r^-1 = r^T)."""
    return np.einsum("...ji,...nj->...ni", r, np.asarray(points, np.float64) - t[..., None, :])


def align_to_mean(joints: np.ndarray, mean_joints: np.ndarray,
                  vertices: np.ndarray | None = None) -> Alignment:
    """Align bodies to the mean body by their shoulder and hip joints.

    Args:
        joints: (J, 3) or (B, J, 3) the body's pose joints (usually at rest).
        mean_joints: (J, 3) the mean body's rest joints (BodyModel.mean_body().joints[0]).
        vertices: optional (V, 3) or (B, V, 3) vertices to align with them.
    Returns:
        Alignment with r, t and the aligned joints (and vertices), float64.
    """
    joints = np.asarray(joints, dtype=np.float64)
    mean = np.asarray(mean_joints, dtype=np.float64)
    if joints.shape[-2:] != (len(POSE_JOINTS), 3) or mean.shape != (len(POSE_JOINTS), 3):
        raise ValueError(f"joints must be (..., {len(POSE_JOINTS)}, 3) and mean_joints "
                         f"({len(POSE_JOINTS)}, 3), got {joints.shape} and {mean.shape}")
    src = np.broadcast_to(mean[LANDMARKS], joints.shape[:-2] + (len(LANDMARKS), 3))
    r, t = kabsch(src, joints[..., LANDMARKS, :])
    aligned_v = None if vertices is None else apply_inverse(r, t, vertices)
    return Alignment(r=r, t=t, vertices=aligned_v, joints=apply_inverse(r, t, joints))


def landmark_error(alignment: Alignment, mean_joints: np.ndarray) -> np.ndarray:
    """RMS distance (m) between the aligned landmarks and the mean body's, per body."""
    diff = alignment.joints[..., LANDMARKS, :] - np.asarray(mean_joints)[LANDMARKS]
    return np.sqrt((diff ** 2).sum(-1).mean(-1))
