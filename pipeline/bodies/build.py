"""One body from its parameters, as the bodies stage stores it: the rest mesh at (identity, shape),
the same identity on the mean shape, joints, measurements and the rigid alignment to the mean body
(float64, metres)."""
from __future__ import annotations

import dataclasses

import numpy as np

from model.body import spaces


@dataclasses.dataclass
class BuiltBody:
    """vertices (V, 3) at (beta_i, beta_s); identity_vertices (V, 3) the identity on the mean
    shape; faces (F, 3); joints (J, 3) rest joints; skin_weights (V, J); measurements (m, rounded
    to the micrometre); alignment r (3, 3), t (3,) to the mean body and its landmark rms (m)."""

    beta_s: np.ndarray
    beta_i: np.ndarray
    vertices: np.ndarray
    identity_vertices: np.ndarray
    faces: np.ndarray
    shell_faces: np.ndarray
    joints: np.ndarray
    skin_weights: np.ndarray
    measurements: dict[str, float]
    alignment: dict


def build_body(model, beta_s: np.ndarray, beta_i: np.ndarray) -> BuiltBody:
    """Evaluate `model` (BodyModel) at shape beta_s (S,) and identity beta_i (K,): the body, its
    identity on the mean shape, the mean body's joints for the alignment, in one batch."""
    import torch

    from model.body import align, measure

    mean_s = np.full(len(spaces.SHAPE_LABELS), spaces.MEAN_SHAPE_VALUE)
    with torch.no_grad():
        out = model.rest(np.stack([beta_s, mean_s, mean_s]), np.stack([beta_i, beta_i, 0 * beta_i]))
    verts = out.vertices.double().cpu().numpy()
    joints = out.rest_joints.double().cpu().numpy()
    m = {k: round(float(v), 6) for k, v in measure.measure(verts[0], model.faces, joints[0]).items()}
    al = align.align_to_mean(joints[0], joints[2])
    err = float(align.landmark_error(al, joints[2]))
    return BuiltBody(beta_s=np.asarray(beta_s, np.float64), beta_i=np.asarray(beta_i, np.float64),
                     vertices=verts[0], identity_vertices=verts[1], faces=np.asarray(model.faces),
                     shell_faces=np.asarray(model.shell_faces), joints=joints[0],
                     skin_weights=model.skin_weights.cpu().numpy(), measurements=m,
                     alignment={"r": al.r.tolist(), "t": al.t.tolist(), "landmark_rms_m": err})
