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
    """(3, 3) proper rotation -> rotation vector (3,), via a quaternion (Shepperd's method, exact
    to rounding for every angle including pi)."""
    R = np.asarray(R, float)
    t = np.trace(R)
    i = int(np.argmax([t, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = np.sqrt(1 + t) / 2
        q = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    else:
        j, k = [(1, 2), (2, 0), (0, 1)][i - 1]
        a = np.sqrt(max(1 + 2 * R[i - 1, i - 1] - t, 0.0)) / 2
        q = np.empty(4)
        q[0], q[i] = (R[k, j] - R[j, k]) / (4 * a), a
        q[1 + j], q[1 + k] = (R[i - 1, j] + R[j, i - 1]) / (4 * a), (R[i - 1, k] + R[k, i - 1]) / (4 * a)
    q = -q if q[0] < 0 else q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-15:
        return 2 * q[1:] / max(q[0], 1e-300)
    return q[1:] / s * (2 * np.arctan2(s, q[0]))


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
    cb = np.hypot(R[0, 0], R[1, 0])  # |cos b|, well conditioned unlike arcsin near +-90 deg
    b = np.arctan2(-R[2, 0], cb)
    if cb > 1e-6:
        a, c = np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock (b = +-90 deg): only a -+ c is defined, put it all into a
        a, c = np.arctan2(-R[1, 2], R[1, 1]), 0.0
    return np.rad2deg([a, b, c])


