"""Alignment of a whole sample (body, garments, posed meshes, skinning transforms) to the mean
body (DESIGN.md section 3): the rigid map (r, t) that best matches the body's rest shoulder and
hip joints to the mean body's (model.body.align) is removed from everything of the sample, so
aligned points are v' = r^T (v - t).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.body import align as body_align


@dataclass
class SampleAlignment:
    """r (3, 3), t (3,): body = r @ mean + t (the body's rest landmarks); landmark_rms (m): the
    residual distance of the aligned landmarks to the mean body's."""

    r: np.ndarray
    t: np.ndarray
    landmark_rms: float

    def points(self, points: np.ndarray) -> np.ndarray:
        """Aligned points (..., N, 3) = r^T (p - t), float64."""
        return body_align.apply_inverse(self.r, self.t, points)

    def vectors(self, vectors: np.ndarray) -> np.ndarray:
        """Aligned directions (..., N, 3) = r^T d (normals, gradients, offsets)."""
        return np.einsum("ji,...nj->...ni", self.r, np.asarray(vectors, np.float64))

    def transforms(self, transforms: np.ndarray) -> np.ndarray:
        """Skinning transforms (..., J, 4, 4) rest -> posed expressed in the aligned frame:
        T' = A^-1 T A with A = [r | t], so T' maps aligned rest points to aligned posed points."""
        a = np.eye(4)
        a[:3, :3], a[:3, 3] = self.r, self.t
        a_inv = np.eye(4)
        a_inv[:3, :3], a_inv[:3, 3] = self.r.T, -self.r.T @ self.t
        return a_inv @ np.asarray(transforms, np.float64) @ a

    def to_dict(self) -> dict:
        return {"r": self.r.tolist(), "t": self.t.tolist(), "landmark_rms": self.landmark_rms}


def alignment_to_mean(rest_joints: np.ndarray, mean_joints: np.ndarray) -> SampleAlignment:
    """The alignment of a body with rest joints (J, 3) to the mean body's rest joints (J, 3)."""
    al = body_align.align_to_mean(rest_joints, mean_joints)
    rms = float(body_align.landmark_error(al, mean_joints))
    return SampleAlignment(r=np.asarray(al.r, np.float64), t=np.asarray(al.t, np.float64), landmark_rms=rms)
