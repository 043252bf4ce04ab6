"""How a garment is held and what that asks of the solver: the vertices on held edge labels and
their attachments to the skin, the pins' stiffness after the release, whether a garment hangs long
below its hold (then more substeps and long-range tethers), and the model of the gravity phases
(settling, posing, collision resolution) built with all of that. Shared by draping, posing and
the collision-resolution pass.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from .config import DrapeConfig
from .garment import ClothMesh


def pin_vertices(cloth: ClothMesh, labels: Sequence[str]) -> np.ndarray:
    """Sorted cloth vertex ids (P,) on the edges labelled `labels` (labels the cloth lacks: none)."""
    ids = [cloth.label_vertices(lab) for lab in labels]
    return np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)


def skin_attachment(x: np.ndarray, body_v: np.ndarray, body_f: np.ndarray, offset: float | None = None):
    """Where points x (P, 3) attach to the body (V, 3) / (F, 3): (faces (P,), barycentric
    coordinates (P, 3), offsets (P,) m along the face normal). The anchor is the closest skin
    point moved `offset` out (the contact distance: a loosely placed waistband is drawn onto the
    skin), or with None as far out as the point is now, at least 0 (a draped garment held as it is)."""
    from model.body.mesh import closest_points

    from .newton_backend import unit_normals  # numpy only: newton itself is imported lazily there

    face, bary, _ = closest_points(x, body_v, body_f)
    if offset is not None:
        return face, bary, np.full(len(x), float(offset))
    tri = body_v[body_f[face]]
    depth = np.einsum("nd,nd->n", x - np.einsum("nc,ncd->nd", bary, tri), unit_normals(tri))
    return face, bary, np.maximum(depth, 0.0)


def held_stiffness(cloth: ClothMesh, pins: np.ndarray, cfg: DrapeConfig) -> np.ndarray:
    """(P,) spring stiffness of each pin after the release: `hold_ke` on `hold_labels`, else 0."""
    return np.where(np.isin(pins, pin_vertices(cloth, cfg.pins.hold_labels)), cfg.pins.hold_ke, 0.0)


def hangs_long(cloth: ClothMesh, cfg: DrapeConfig) -> bool:
    """Whether the garment is held at the waist (vertices on `pins.hold_labels`) and its cloth
    reaches more than `solver.long_drop` below that hold (trousers, long skirts): such a garment
    is simulated with `solver.long_substeps` (see there)."""
    held = pin_vertices(cloth, cfg.pins.hold_labels)
    if not len(held):
        return False
    return float(cloth.vertices[held, 2].mean() - cloth.vertices[:, 2].min()) > cfg.solver.long_drop


def tethers_for(cloth: ClothMesh, cfg: DrapeConfig):
    """The long-range tethers (`pipeline.sim.tethers`) of a garment that hangs long from its waist
    hold, anchored on the held vertices; None for any other garment or with `pins.tethers` off."""
    from .tethers import geodesic_tethers

    if not cfg.pins.tethers or not hangs_long(cloth, cfg):
        return None
    return geodesic_tethers(cloth, pin_vertices(cloth, cfg.pins.hold_labels), cfg.pins.tether_slack)


def solver_for(cloth: ClothMesh, cfg: DrapeConfig) -> DrapeConfig:
    """`cfg` with the substeps this garment needs: at least `solver.long_substeps` if it hangs long."""
    s = cfg.solver
    if not hangs_long(cloth, cfg) or s.substeps >= s.long_substeps:
        return cfg
    return replace(cfg, solver=replace(s, substeps=s.long_substeps))


def gravity_sim(specs, cfg: DrapeConfig, device: str, self_contact: bool, pin_ke):
    """A ClothSim of worlds `specs` (newton_backend.WorldSpec) in a gravity phase: contact with
    friction, pins at `pin_ke` (one value or per world), gravity, air damping, cloth self-contact
    if `self_contact`, and the tethers of the garments that hang long (`tethers_for`)."""
    from .newton_backend import ClothSim

    sim = ClothSim(specs, cfg.cloth, cfg.contact, cfg.solver, device, cfg.self_contact if self_contact else None)
    sim.set_contact(cfg.contact.ke, cfg.contact.mu)
    sim.set_pins(pin_ke)
    sim.set_gravity(cfg.solver.gravity)
    sim.air_damping = cfg.solver.air_damping
    sim.set_tethers([tethers_for(spec.cloth, cfg) for spec in specs])
    return sim
