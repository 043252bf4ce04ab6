"""Fixtures: hand-written measurement dicts and real Anny bodies (model.body) with landmarks."""
from __future__ import annotations

import numpy as np
import pytest

SMALL = dict(height=1.55, chest=0.82, waist=0.66, hips=0.88, shoulder_width=0.36, arm_length=0.52, inseam=0.70,
             neck=0.33)
LARGE = dict(height=1.90, chest=1.15, waist=1.02, hips=1.12, shoulder_width=0.48, arm_length=0.64, inseam=0.88,
             neck=0.42)
# Anny phenotypes (gender, age, muscle, weight, height, proportions) of the bodies the box-mesh
# tests dress: the mean body and a heavy, tall one.
BODY_SHAPES = {"mean": [0.5] * 6, "heavy": [0.9, 0.6, 0.6, 0.9, 0.8, 0.5]}


@pytest.fixture(scope="session", params=[SMALL, LARGE], ids=["small", "large"])
def measurements(request):
    return dict(request.param)


@pytest.fixture(scope="session")
def anny_bodies(body_model):
    """name -> (vertices (V, 3), skin faces (F, 3), landmarks, measurements) of real Anny bodies.
    Builds the Anny cache the first time (~46 s); later runs load it in ~2 s."""
    from model.body.measure import measure
    from pipeline.patterns import landmarks_from_joints
    from pipeline.patterns.programs.base import MEASUREMENT_KEYS, OPTIONAL_MEASUREMENT_KEYS

    model = body_model
    out = {}
    for name, beta in BODY_SHAPES.items():
        rest = model.rest(np.array([beta]))
        v = rest.rest_vertices[0].detach().cpu().numpy().astype(np.float64)
        j = rest.rest_joints[0].detach().cpu().numpy().astype(np.float64)
        faces = np.asarray(model.shell_faces, np.int64)
        m = measure(v, model.faces, j)
        keep = (*MEASUREMENT_KEYS, *OPTIONAL_MEASUREMENT_KEYS)  # what drafting reads, as the bodies stage measures
        out[name] = (v, faces, landmarks_from_joints(model.joint_names, j), {k: m[k] for k in keep})
    return out
