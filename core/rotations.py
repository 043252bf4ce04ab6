"""Rotation conversions in numpy (vectorised over leading axes): axis-angles, matrices,
quaternions (x, y, z, w), Euler angles of any Tait-Bryan order, slerp. The one rotation module of
the project (BVH, retargeting, poses, posing, sewing-pattern placements, GarmentCode files)."""
from __future__ import annotations

import numpy as np

_AXES = {"X": 0, "Y": 1, "Z": 2}


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """(..., 3, 3) from axis-angles (..., 3) in radians (Rodrigues)."""
    r = np.asarray(rotvec, np.float64)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    axis = r / np.where(angle > 1e-12, angle, 1.0)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(r.shape[:-1] + (3, 3))
    s, c = np.sin(angle)[..., None], np.cos(angle)[..., None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), w >= 0, from rotation matrices (..., 3, 3) (Shepperd's method:
    build from the largest of w, x, y, z for accuracy)."""
    m = np.asarray(m, np.float64)
    tr = np.trace(m, axis1=-2, axis2=-1)
    d = np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], tr], -1)
    k = d.argmax(-1)
    # Candidates, each scaled by 4 times its largest component.
    cands = np.stack([
        np.stack([1 + 2 * m[..., 0, 0] - tr, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
        np.stack([m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - tr,
                  m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 + 2 * m[..., 2, 2] - tr, m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1], 1 + tr], -1),
    ], -2)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Axis-angles (..., 3), angle in [0, pi], from unit quaternions (..., 4)."""
    q = np.where(q[..., 3:] < 0, -q, q)
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2 * np.arctan2(s, w)
    # angle / sin(angle / 2) -> 2 as the angle -> 0.
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale[..., None]


def matrix_to_rotvec(m: np.ndarray) -> np.ndarray:
    """Axis-angles (..., 3) from rotation matrices (..., 3, 3)."""
    return quat_to_rotvec(matrix_to_quat(m))


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    r = np.asarray(rotvec, np.float64)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    axis = r / np.where(angle > 1e-12, angle, 1.0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], -1)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (..., 4) at t (...,) in [0, 1], shortest arc."""
    dot = (q0 * q1).sum(-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot).clip(-1.0, 1.0)
    omega = np.arccos(dot)
    so = np.sin(omega)
    near = so < 1e-8  # nearly equal: linear interpolation is exact enough
    w0 = np.where(near, 1 - t, np.sin((1 - t) * omega) / np.where(near, 1.0, so))
    w1 = np.where(near, t, np.sin(t * omega) / np.where(near, 1.0, so))
    q = w0[..., None] * q0 + w1[..., None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` (radians, (...,)) about the X, Y or Z axis."""
    a = np.asarray(angle, np.float64)
    c, s = np.cos(a), np.sin(a)
    i = _AXES[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    m = np.zeros(a.shape + (3, 3))
    m[..., i, i] = 1.0
    m[..., j, j], m[..., j, k], m[..., k, j], m[..., k, k] = c, -s, s, c
    return m


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """R = R_order[0](a0) R_order[1](a1) R_order[2](a2) for angles (..., 3) in radians, as BVH
    channels are applied (intrinsic, in listed order)."""
    a = np.asarray(angles, np.float64)
    return (axis_rotation(order[0], a[..., 0]) @ axis_rotation(order[1], a[..., 1])
            @ axis_rotation(order[2], a[..., 2]))


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """The inverse of euler_to_matrix for a Tait-Bryan order (3 distinct axes), radians (..., 3);
    the middle angle is in [-pi/2, pi/2]. At gimbal lock (middle angle +-90 deg) only one
    combination of the outer angles is defined: the first is set to 0."""
    i, j, k = (_AXES[c] for c in order)
    if len({i, j, k}) != 3:
        raise ValueError(f"euler order must use three distinct axes, got {order!r}")
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders (XYZ, YZX, ZXY)
    m = np.asarray(m, np.float64)
    cb = np.hypot(m[..., i, i], m[..., i, j])  # |cos b|: well conditioned, unlike arcsin near +-90 deg
    b = np.arctan2(s * m[..., i, k], cb)
    lock = cb < 1e-6
    a = np.where(lock, 0.0, np.arctan2(-s * m[..., j, k], m[..., k, k]))
    c = np.where(lock, np.arctan2(s * m[..., j, i], m[..., j, j]), np.arctan2(-s * m[..., i, j], m[..., i, i]))
    return np.stack([a, b, c], -1)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotation taking direction a (..., 3) to direction b (..., 3)."""
    a = np.asarray(a, float) / np.linalg.norm(a, axis=-1, keepdims=True)
    b = np.asarray(b, float) / np.linalg.norm(b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(s, (a * b).sum(-1, keepdims=True))
    # Antiparallel: any axis normal to a works; pick one from the least aligned world axis.
    helper = np.eye(3)[np.abs(a).argmin(-1)]
    normal = np.cross(a, helper)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    axis = np.where(s > 1e-9, axis / np.where(s > 1e-9, s, 1.0), normal)
    return rotvec_to_matrix(axis * angle)


def basis_rotvec(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle of the rotation taking the axes (e1, e2, e3) to the orthonormal frame
    (u, v, u x v), u and v (..., 3)."""
    u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
    return matrix_to_rotvec(np.stack([u, v, np.cross(u, v)], axis=-1))
