"""Cloth self-contact (Newton VBD): a sheet dropped onto another sheet lying on a block rests on
it instead of passing through; without self-contact the same drop ends in the lower sheet."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import ClothMesh, DrapeConfig, SelfContactConfig, self_intersections


def _sheet(n: int, size: float, z: float, angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A flat square sheet of n x n vertices, side `size` m, at height z, turned by `angle` rad
    about Z: (vertices (n*n, 3), faces (F, 3), rest uv (n*n, 2))."""
    u = np.linspace(-size / 2, size / 2, n)
    uu, vv = np.meshgrid(u, u, indexing="ij")
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    c, s = np.cos(angle), np.sin(angle)
    xy = uv @ np.array([[c, s], [-s, c]])
    idx = np.arange(n * n).reshape(n, n)
    a, b, d, e = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, d], 1)])
    return np.c_[xy, np.full(len(xy), z)], faces, uv


def _two_sheets() -> ClothMesh:
    """A lower sheet resting 5 mm above the block top (z = 0) and an upper one 3 cm above it,
    turned by 30 deg, so that falling through would be visible everywhere."""
    lo_v, lo_f, lo_uv = _sheet(9, 0.24, 0.005 + DrapeConfig().cloth.radius, 0.0)
    hi_v, hi_f, hi_uv = _sheet(9, 0.16, 0.035, np.pi / 6)
    v = np.concatenate([lo_v, hi_v])
    f = np.concatenate([lo_f, hi_f + len(lo_v)])
    uv = np.concatenate([lo_uv, hi_uv])
    return ClothMesh(v, f, uv[f], np.r_[np.zeros(len(lo_f)), np.ones(len(hi_f))].astype(np.int64),
                     np.full(len(v), -1), ["lower", "upper"], [])


def _block() -> tuple[np.ndarray, np.ndarray]:
    """A closed box 0.6 x 0.6 x 0.2 m with its top face at z = 0 (the collider)."""
    lo, hi = np.array([-0.3, -0.3, -0.2]), np.array([0.3, 0.3, 0.0])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners, faces


def _drop(self_contact: SelfContactConfig, frames: int = 45) -> np.ndarray:
    from pipeline.sim.newton_backend import ClothSim, WorldSpec

    cloth = _two_sheets()
    bv, bf = _block()
    cfg = DrapeConfig()
    sim = ClothSim([WorldSpec(cloth, bv, bf)], cfg.cloth, cfg.contact, cfg.solver, "cpu", self_contact)
    sim.set_contact(cfg.contact.ke, cfg.contact.mu)
    sim.set_gravity(cfg.solver.gravity)
    for _ in range(frames):
        sim.step_frame()
    return sim.positions()[0]


@pytest.mark.parametrize("enabled", [True, False])
def test_falling_sheet_rests_on_the_lower_sheet_only_with_self_contact(enabled):
    sc = SelfContactConfig(enabled=enabled)
    x = _drop(sc)
    cloth = _two_sheets()
    n_lo = 81
    lower, upper = x[:n_lo], x[n_lo:]
    assert np.isfinite(x).all()
    # the upper sheet lies over the lower one (its vertices are within the lower sheet's square)
    above = np.abs(upper[:, :2]).max(1) < 0.11
    gap = upper[above, 2].mean() - lower[:, 2].mean()
    if enabled:
        # it rests on the lower sheet, about a self-contact margin above it, and no triangle of
        # one sheet passes through the other
        assert gap > 0.6 * sc.margin, gap
        assert self_intersections(x, cloth.faces) == 0
    else:
        # without self-contact it falls into the lower sheet, down to the block's contact height
        assert gap < 0.3 * sc.margin, gap
