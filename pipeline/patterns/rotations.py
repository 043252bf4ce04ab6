"""Small rotation helpers: rotation vectors, matrices, and the Euler angles GarmentCode writes.

GarmentCode's loader and box-mesh builder turn a panel's "rotation" (degrees) into
R = Rz(c) @ Ry(b) @ Rx(a), i.e. rotations about the fixed x, then y, then z axes (Maya's xyz
order; scipy's extrinsic "xyz").
"""
from __future__ import annotations

import numpy as np



def rotvec_to_matrix(r) -> np.ndarray:
    """Rodrigues: rotation vector (3,) radians -> (3, 3)."""
    r = np.asarray(r, float)
    theta = float(np.linalg.norm(r))
    if theta < 1e-15:
        return np.eye(3)
    k = r / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


def matrix_to_rotvec(R) -> np.ndarray:
    """(3, 3) proper rotation -> rotation vector (3,), robust near 0 and pi."""
    R = np.asarray(R, float)
    cos = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    theta = float(np.arccos(cos))
    if theta < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.pi - theta < 1e-6:  # sin(theta) ~ 0: the axis from the symmetric part (R + I)/2 = k k^T
        B = (R + np.eye(3)) / 2
        i = int(np.argmax(np.diag(B)))
        k = B[:, i] / np.sqrt(max(B[i, i], 1e-30))
        k = -k if k @ w < 0 else k
        return theta * k / np.linalg.norm(k)
    return theta * w / (2 * np.sin(theta))


def basis_rotvec(u, v) -> tuple[float, float, float]:
    """Rotation vector of the rotation taking panel axes (e1, e2, e3) to (u, v, u x v)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    return tuple(matrix_to_rotvec(np.stack([u, v, np.cross(u, v)], axis=1)))


def _axis(i, a):
    c, s = np.cos(a), np.sin(a)
    j, k = [(1, 2), (2, 0), (0, 1)][i]
    R = np.eye(3)
    R[j, j], R[j, k], R[k, j], R[k, k] = c, -s, s, c
    return R


def euler_xyz_to_matrix(deg) -> np.ndarray:
    """GarmentCode rotation (degrees a, b, c) -> Rz(c) Ry(b) Rx(a)."""
    a, b, c = np.deg2rad(np.asarray(deg, float))
    return _axis(2, c) @ _axis(1, b) @ _axis(0, a)


def matrix_to_euler_xyz(R) -> np.ndarray:
    """Inverse of euler_xyz_to_matrix (one of the equivalent solutions), degrees (3,)."""
    R = np.asarray(R, float)
    b = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    if abs(np.cos(b)) > 1e-9:
        a, c = np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything into a
        a, c = np.arctan2(-R[1, 2], R[1, 1]), 0.0
    return np.rad2deg([a, b, c])


