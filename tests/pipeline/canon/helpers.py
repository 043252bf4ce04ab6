"""Test material shared by the canon and fields tests: Anny bodies and unsimulated garments
(pattern box meshes placed ~2 cm around the body, stitch pairs welded into closed seams)."""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

MEAN = [0.5] * 6
HEAVY = [0.8, 0.6, 0.6, 0.8, 0.7, 0.5]


@dataclass
class TestBody:
    beta: np.ndarray      # (1, 6)
    vertices: np.ndarray  # (V, 3) rest
    joints: np.ndarray    # (J, 3) rest
    faces: np.ndarray     # (F, 3) skin shell
    weights: np.ndarray   # (V, J)


@dataclass
class TestGarment:
    vertices: np.ndarray  # (N, 3) welded
    faces: np.ndarray
    panel_id: np.ndarray  # (N,)
    panel_names: list
    panel_frames: list    # placement frame per panel (torso, arm_l, ...)
    hem: np.ndarray       # (N,) bool vertices on a hem edge
    seam: np.ndarray      # (N,) bool vertices where panels are sewn together (welded from several)


def body_model():
    from tests import body_models

    return body_models.float64()


@functools.lru_cache(maxsize=4)
def body(shape: tuple = tuple(MEAN)) -> TestBody:
    m = body_model()
    beta = np.asarray([shape], np.float64)
    rest = m.rest(beta)
    return TestBody(beta=beta, vertices=rest.rest_vertices[0].numpy().copy(), joints=rest.rest_joints[0].numpy().copy(),
                    faces=np.asarray(m.shell_faces, np.int64), weights=m.skin_weights.numpy().copy())


@functools.lru_cache(maxsize=8)
def box_mesh(design: tuple, shape: tuple = tuple(MEAN), edge_length: float = 0.02):
    """(BoxMesh, Pattern) of design (tuple of (key, value) pairs) on the body of shape."""
    from model.body.measure import measure
    from pipeline.patterns import BoxMeshConfig, build_box_mesh, build_pattern, design_from_dict, landmarks_from_joints

    b = body(shape)
    m = body_model()
    pattern = build_pattern(design_from_dict(dict(design)), measure(b.vertices, m.faces, b.joints))
    box = build_box_mesh(pattern, b.vertices, b.faces, landmarks_from_joints(m.joint_names, b.joints),
                         BoxMeshConfig(edge_length=edge_length))
    return box, pattern


@functools.lru_cache(maxsize=8)
def garment(design: tuple, shape: tuple = tuple(MEAN), edge_length: float = 0.02) -> TestGarment:
    """A welded box-mesh garment of design (tuple of (key, value) pairs) on the body of shape."""
    from core.mesh import weld

    box, pattern = box_mesh(design, shape, edge_length)
    v, f, mapping, _ = weld(box.vertices, box.faces, box.stitch_pairs)
    panel = np.zeros(len(v), np.int64)
    panel[mapping] = box.panel_id
    hem = np.zeros(len(v), bool)
    labels = np.array(list(box.label_names) + [""])[box.edge_label]
    hem[mapping[labels == "hem"]] = True
    first = np.full(len(v), -1, np.int64)
    first[mapping] = box.panel_id
    seam = np.zeros(len(v), bool)
    seam[mapping[box.panel_id != first[mapping]]] = True  # a box vertex of another panel welded in
    return TestGarment(vertices=v, faces=f, panel_id=panel, panel_names=list(box.panel_names),
                       panel_frames=[p.placement.frame for p in pattern.panels], hem=hem, seam=seam)


def joint_ids(*names: str) -> list[int]:
    from model.body.spaces import POSE_JOINTS

    return [POSE_JOINTS.index(n) for n in names]
