"""The shared rotation module: Euler angles of every Tait-Bryan order round-trip, gimbal lock
included; axis-angles, quaternions and panel frames agree."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from core import rotations as rot

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


@pytest.mark.parametrize("order", ORDERS)
def test_euler_round_trip_every_order(order):
    rng = np.random.default_rng(0)
    angles = rng.uniform([-np.pi, -np.pi / 2 + 1e-3, -np.pi], [np.pi, np.pi / 2 - 1e-3, np.pi], (200, 3))
    m = rot.euler_to_matrix(angles, order)
    back = rot.matrix_to_euler(m, order)
    assert np.allclose(back, angles, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [np.pi / 2, -np.pi / 2])
def test_euler_at_gimbal_lock_gives_the_same_rotation(order, middle):
    angles = np.array([0.4, middle, -1.1])
    m = rot.euler_to_matrix(angles, order)
    back = rot.matrix_to_euler(m, order)
    assert back[0] == 0.0 and np.isclose(back[1], middle)
    assert np.allclose(rot.euler_to_matrix(back, order), m, atol=1e-9)


def test_rotvec_matrix_quaternion_agree_up_to_pi():
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    r = axis * rng.uniform(0, np.pi, (100, 1))
    r[0] = [0.0, np.pi, 0.0]  # exactly pi
    assert np.allclose(rot.matrix_to_rotvec(rot.rotvec_to_matrix(r)), r, atol=1e-9)
    assert np.allclose(rot.quat_to_rotvec(rot.rotvec_to_quat(r)), r, atol=1e-9)


def test_basis_rotvec_takes_the_axes_to_the_frame():
    u, v = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    m = rot.rotvec_to_matrix(rot.basis_rotvec(u, v))
    assert np.allclose(m @ np.eye(3), np.stack([u, v, np.cross(u, v)], 1))
