"""Skin attachments (PinConfig.hold_labels): anchors sit on the skin and move with the body."""
from __future__ import annotations

import numpy as np

from pipeline.sim import DrapeConfig
from pipeline.sim.holds import held_stiffness, pin_vertices, skin_attachment


def _rotation(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def test_anchors_reproduce_points_and_follow_a_rigid_motion():
    import trimesh

    from pipeline.sim.newton_backend import skin_anchors

    # a convex skin: a point just above a face's interior has that face as its closest
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.15)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    rng = np.random.default_rng(0)
    face = rng.choice(len(f), 50, replace=False)
    bary = rng.dirichlet([4.0, 4.0, 4.0], 50)
    tri = v[f[face]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    x = np.einsum("nc,ncd->nd", bary, tri) + 0.006 * normal  # 6 mm off the skin, like a draped band
    att = skin_attachment(x, v, f)
    np.testing.assert_allclose(skin_anchors(v, f, att), x, atol=1e-6)
    np.testing.assert_allclose(att[2], 0.006, atol=1e-6)
    r, t = _rotation(30.0), np.array([0.1, -0.2, 0.05])
    np.testing.assert_allclose(skin_anchors(v @ r.T + t, f, att), x @ r.T + t, atol=1e-6)
    # a fixed offset snaps the anchors onto the skin at that distance
    snapped = skin_anchors(v, f, skin_attachment(x, v, f, 0.002))
    np.testing.assert_allclose(np.linalg.norm(snapped - x, axis=1), 0.004, atol=1e-5)


def test_only_held_labels_keep_their_stiffness(drapes):
    garment = drapes["skirt"][0].garment
    cfg = DrapeConfig()
    pins = pin_vertices(garment, ("waist", "hem"))
    ke = held_stiffness(garment, pins, cfg)
    waist = np.isin(pins, garment.label_vertices("waist"))
    assert waist.any() and (~waist).any()
    assert (ke[waist] == cfg.pins.hold_ke).all() and (ke[~waist] == 0).all()


def test_held_waistband_rides_with_the_body(drapes, small_body):
    """Two worlds without gravity: in one the body rises 2 cm over 10 frames, in the other it
    stays. The attached waistband rises with its body (with anchors left behind it would stay
    where it was draped: its springs of 1 kN/m would hold it there); the still world tells what
    the cloth does by itself. The band may coast a few millimetres past the body when it stops."""
    from pipeline.sim.newton_backend import ClothSim, WorldSpec

    garment, cfg = drapes["skirt"][0].garment, DrapeConfig()
    pins = pin_vertices(garment, cfg.pins.hold_labels)
    skin = skin_attachment(garment.vertices[pins], small_body.rest_vertices, small_body.faces)
    spec = WorldSpec(garment, small_body.rest_vertices, small_body.faces, None, pins, skin)
    sim = ClothSim([spec, spec], cfg.cloth, cfg.contact, cfg.solver)
    sim.set_pins(cfg.pins.hold_ke)
    for k in range(1, 11):
        sim.set_body(0, small_body.rest_vertices + [0.0, 0.0, 0.002 * k], np.array([0.0, 0.0, 0.12]))
        sim.step_frame()
    sim.set_body(0, small_body.rest_vertices + [0.0, 0.0, 0.02])  # it stops: the skin's velocity is 0
    for _ in range(10):
        sim.step_frame()
    moved, still = (x[pins, 2] - garment.vertices[pins, 2] for x in sim.positions())
    rise = float(np.median(moved - still))
    assert 0.015 < rise < 0.03, (rise, np.percentile(moved, [5, 50, 95]), np.percentile(still, [5, 50, 95]))
