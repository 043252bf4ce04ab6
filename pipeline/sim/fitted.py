"""A fitted (or generated) sample's garment as the `pose` stage's cloth: body and garment apart,
the garment at rest on the body it will be simulated on.

Why here: it needs the four-space model (torch, `model.generate`) and the simulator's cloth types
and collision pass (newton behind `pipeline.sim.newton_backend`); `model` may not import
`pipeline` (tests/test_import_boundaries.py), so the bridge lives on the simulator's side.

The collider is the Anny body at the sample's shape (`SimBody.from_model(BodyModel(), beta_s)`),
not the model's own extracted body: it is what the `pose` stage simulates and gates against (a
closed 13,718-vertex skin with its skinning weights, posed by Anny's LBS per frame), the shape
space of the model is trained to put garments on exactly that body, and the model's body differs
from it only by its identity code (the head and face, above any garment) and by its extraction
error. The pose-space animation (`pipeline.sim.physics_animate`) keeps the model's body.

`fitted_garment` (numbered as it runs):
  1. the canonical garment: the clothing UDF's offset-shell extraction (`compose.garment_mesh`)
     at the mean shape, the body it is told inside from being the sample's identity;
  2. cleaned for simulation (`pipeline.sim.remesh`: specks, pinholes, slivers, at most
     `max_vertices`);
  3. moved to the sample's shape at rest by the model's shape field (`compose.deform_vertices`
     with no pose): the rest shape (after step 5), each triangle flattened isometrically into
     `face_uv` (the cloth's rest metric is the fitted garment's own);
  4. held as the pose stage holds a garment: a lower garment (its top below the waist +
     `LOWER_TOP` of the way to the neck, the rule `pipeline.patterns.waistline` applies to imported
     patterns) gets its top boundary loop within `WAIST_DROP` of the loop's top labelled "waist",
     so `PinConfig.hold_labels` attach it to the skin; a top rests on the shoulders, unheld;
  5. vertices the model left inside the Anny body are pushed out (`resolve.push_out`, the pose
     stage's push) before anything moves; no settling frames here: the lead-in settles it;
  6. the tether anchors (`resting_anchors`): where the garment rests on the body (its vertices
     within the contact band over skin that faces up: shoulders, hips) and its held vertices.
     VBD with the pose stage's few iterations converges slowly on a large mesh's global mode, so a
     garment whose rest shape is already its worn shape sags under gravity far beyond its fabric's
     stiffness (measured on a 4.4k-vertex fitted T-shirt, nothing else changed: 5.4 cm down and mean
     stretch 1.063 after 10 frames at rest, 1.9 cm and 1.023 at 4x the iterations); the pose
     stage's long-range tethers (`pipeline.sim.tethers`) from these anchors stop that sag, and
     are slack wherever the cloth is not stretched (they only cap each vertex's distance from its
     anchor at the rest geodesic distance plus `PinConfig.tether_slack`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import DrapeConfig
from .garment import ClothMesh
from .motion import SimBody
from .remesh import CleanConfig, clean_garment_mesh

Mesh = tuple[np.ndarray, np.ndarray]


class GarmentError(ValueError):
    """A sample whose garment cannot be simulated (none extracted, nothing left after cleaning)."""


@dataclass
class FittedGarment:
    """cloth: the garment at rest on `body` (vertices (N, 3) m after the collision pass, face_uv
    from the fitted rest shape, "waist" labels where held); canonical (N, 3) m: the same vertices
    in the model's canonical space (mean shape, rest pose), so the pose-space animation of exactly
    these vertices can be compared vertex by vertex; body: the posable Anny collider at the
    sample's shape; report: JSON-ready figures of every step."""

    cloth: ClothMesh
    canonical: np.ndarray
    body: SimBody
    anchors: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    report: dict = field(default_factory=dict)


def flat_face_uv(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3, 2) m: each triangle of vertices x (N, 3) laid flat with its edge lengths kept
    (corner 0 at the origin, corner 1 on +u): the rest metric of a cloth whose rest shape is x."""
    p0, p1, p2 = (np.asarray(x, np.float64)[faces[:, k]] for k in range(3))
    e1, d = p1 - p0, p2 - p0
    l1 = np.linalg.norm(e1, axis=1)
    u = e1 / np.maximum(l1, 1e-30)[:, None]
    a = (d * u).sum(1)
    b = np.linalg.norm(d - a[:, None] * u, axis=1)
    uv = np.zeros((len(faces), 3, 2))
    uv[:, 1, 0], uv[:, 2, 0], uv[:, 2, 1] = l1, a, b
    return uv


def waist_vertices(x: np.ndarray, faces: np.ndarray, waist_z: float, neck_z: float) -> np.ndarray:
    """(K,) ids of the vertices x (N, 3) a lower garment is held by: empty for a garment reaching
    above waist_z + LOWER_TOP (neck_z - waist_z) (a top, a dress) or without a boundary; else the
    vertices of its highest boundary loop within WAIST_DROP m of that loop's top."""
    from core.mesh import boundary_edge_loops
    from pipeline.patterns.waistline import LOWER_TOP, WAIST_DROP

    if float(x[:, 2].max()) > waist_z + LOWER_TOP * (neck_z - waist_z):
        return np.zeros(0, np.int64)
    border, label = boundary_edge_loops(faces)
    if not len(border):
        return np.zeros(0, np.int64)
    top = np.full(int(label.max()) + 1, -np.inf)
    np.maximum.at(top, label, x[border].max(axis=1)[:, 2])
    loop = int(np.argmax(top))
    ids = np.unique(border[label == loop])
    return ids[x[ids, 2] >= top[loop] - WAIST_DROP]


def rest_cloth(x: np.ndarray, faces: np.ndarray, held: np.ndarray) -> ClothMesh:
    """The ClothMesh of a garment at rest at x (N, 3) (rest metric from x, one panel), its `held`
    vertices labelled "waist"."""
    label = np.full(len(x), -1, np.int64)
    label[held] = 0
    return ClothMesh(np.asarray(x, np.float64), np.asarray(faces, np.int64), flat_face_uv(x, faces),
                     np.zeros(len(faces), np.int64), label, ["fitted"], ["waist"])


def _body_heights(body_model, beta_s: np.ndarray, rest_v: np.ndarray) -> tuple[float, float]:
    """(waist height, neck joint height) m of the Anny body at beta_s (6,) (model.body.measure)."""
    import torch

    from model.body.measure import measure
    from model.body.spaces import POSE_JOINTS
    from model.body.threads import one_torch_thread

    with torch.no_grad(), one_torch_thread():
        joints = body_model.rest_joints(np.asarray(beta_s, np.float64)[None])[0].double().cpu().numpy()
    m = measure(rest_v, np.asarray(body_model.faces), joints)
    waist = m["waist_height"] + float(rest_v[:, 2].min()) if np.isfinite(m["waist_height"]) else \
        float(joints[POSE_JOINTS.index("spine1"), 2])
    return waist, float(joints[POSE_JOINTS.index("neck"), 2])


def fitted_garment(model, sample, body_model, grid, drape: DrapeConfig = DrapeConfig(),
                   clean: CleanConfig = CleanConfig(), device: str = "cpu") -> FittedGarment:
    """The sample's garment at rest on the Anny body at its shape (the module doc's steps).

    model: a FourSpaceModel; sample: a resolved `model.generate.session.Sample` (its pose is not
    used); body_model: model.body.BodyModel; grid: the extraction GridConfig; drape: the cloth,
    contact and collision-pass settings (the pose stage's `PoseConfig.drape`). GarmentError where
    no garment comes out."""
    import time

    from model.generate import compose

    from .resolve import inside_body, push_offset, push_out

    t0 = time.perf_counter()
    gv, gf = compose.garment_mesh(model, sample.z_c, grid, sample.z_i)
    if len(gf) == 0:
        raise GarmentError("the sample's garment code gives no garment surface (a body-only fit, or a code far "
                           "from the clothing space); give a clothed fit's sample.json or a \"garment\" code")
    extracted = time.perf_counter() - t0
    try:
        cv, cf, report = clean_garment_mesh(gv, gf, clean)
    except ValueError as exc:
        raise GarmentError(f"the extracted garment cannot be cleaned for simulation: {exc}") from None
    if len(cf) < 20:
        raise GarmentError(f"the extracted garment has only {len(cf)} triangles after cleaning (specks, not cloth)")
    rest = compose.deform_vertices(model, cv, sample.z_i, sample.z_c, sample.beta_s, None, None).astype(np.float64)
    body = SimBody.from_model(body_model, sample.beta_s)
    waist_z, neck_z = _body_heights(body_model, sample.beta_s, body.rest_vertices)
    held = waist_vertices(rest, cf, waist_z, neck_z)
    inside, depth = inside_body(rest, body.rest_vertices, body.faces)
    x = push_out(rest, inside, body.rest_vertices, body.faces, push_offset(drape))
    # the rest metric is the garment as it sits on the collider: measured from the unpushed shape, the
    # edges round a neckline the model sank 6 mm into the neck started 1.6x stretched (polo fit)
    cloth = rest_cloth(x, cf, held)
    anchors = resting_anchors(x, body.rest_vertices, body.faces, drape) if drape.pins.tethers else held[:0]
    anchors = np.union1d(anchors, held)
    report.update({"extracted_vertices": int(len(gv)), "held_vertices": int(len(held)),
                   "lower_garment": bool(len(held)),
                   "tether_anchors": int(len(anchors)), "waist_z": waist_z, "neck_z": neck_z,
                   "rest_inside": int(len(inside)), "rest_max_depth_m": float(depth.max(initial=0.0)),
                   "extract_seconds": extracted, "seconds": time.perf_counter() - t0})
    return FittedGarment(cloth, cv, body, anchors, report)


def resting_anchors(x: np.ndarray, body_v: np.ndarray, body_f: np.ndarray, drape: DrapeConfig,
                    min_up: float = 0.7) -> np.ndarray:
    """(K,) ids of the garment vertices x (N, 3) that rest on the body (V, 3) / (F, 3): within the
    contact band (radius + margin + gap, m) of a skin face whose outward normal's z is at least
    `min_up` (the tops of the shoulders, the hips' shelf): where the body carries the cloth."""
    from model.body.mesh import closest_points

    from .newton_backend import unit_normals  # numpy only

    face, bary, dist = closest_points(x, body_v, body_f)
    up = unit_normals(body_v[body_f[face]])[:, 2]
    c = drape.contact
    return np.flatnonzero((np.abs(dist) <= drape.cloth.radius + c.margin + c.gap) & (up >= min_up))
