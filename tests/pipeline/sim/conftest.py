"""Fixtures: a real (small) Anny body, coarse box meshes of a T-shirt and a skirt made for it,
and their drapes (computed once per session; they take most of the sim tests' time)."""
from __future__ import annotations

import numpy as np
import pytest

import newton  # noqa: F401
import igl  # noqa: F401

import torch  # noqa: E402

# One torch thread, as in the whole suite (tests/model/*/conftest.py) and in the DAG's body
# evaluation: cloth is chaotic, so bodies that differ in their last bits with the thread count
# would give different drapes here and there.
torch.set_num_threads(1)

# A short body (height phenotype 0.2, ~1.5 m) keeps the coarse garments at 500-700 vertices.
SMALL_BETA = [0.5, 0.5, 0.5, 0.5, 0.2, 0.5]
# name -> (design, box-mesh edge length m): coarse meshes (~950 and ~530 vertices) keep CPU tests
# fast; a roomy scoop-neck tee, because the default tee's armholes and crew neckline are smaller
# than this body's arm root and neck base (the drape would be over-stretched there).
DESIGNS = {"tshirt": ({"type": "tshirt", "ease": 0.3, "neck_style": "scoop"}, 0.025),
           "skirt": ({"type": "skirt"}, 0.03)}


@pytest.fixture(scope="session")
def small_body(body_model):
    from pipeline.sim import SimBody

    return SimBody.from_model(body_model, SMALL_BETA)


def make_box(body_model, body, design: dict, edge: float):
    from model.body.measure import measure
    from model.body.spaces import POSE_JOINTS
    from pipeline.patterns import BoxMeshConfig, build_box_mesh, build_pattern, landmarks_from_joints

    joints = body_model.rest_joints(np.array([SMALL_BETA]))[0].detach().double().numpy()
    m = measure(body.rest_vertices, body_model.faces, joints)
    return build_box_mesh(build_pattern(design, m), body.rest_vertices, body.faces,
                          landmarks_from_joints(POSE_JOINTS, joints), BoxMeshConfig(edge_length=edge))


@pytest.fixture(scope="session")
def boxes(body_model, small_body):
    return {name: make_box(body_model, small_body, d, h) for name, (d, h) in DESIGNS.items()}


@pytest.fixture(scope="session")
def drapes(boxes, small_body):
    """name -> (DrapeResult, wall seconds) with the default DrapeConfig on the CPU."""
    import time

    from pipeline.sim import DrapeConfig, drape

    out = {}
    for name, box in boxes.items():
        t = time.perf_counter()
        out[name] = (drape(box, small_body, DrapeConfig()), time.perf_counter() - t)
    return out
