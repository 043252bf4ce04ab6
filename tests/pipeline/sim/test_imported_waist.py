"""An imported lower garment with no labels hangs from its waist: our own skirt exported as a
GarmentCode file with every label stripped (as the 2021 templates come) is imported onto a real
body (its waistline found and labelled), draped at the defaults, and stays at the waist; the same
drape without the waist hold slides down past the gate's drop limit."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from pipeline.sim import DrapeConfig, QualityThresholds


def _unlabelled_skirt_file(tmp_path, small_body, body_model):
    from model.body.measure import measure
    from pipeline.patterns import build_pattern, nominal_landmarks, to_garmentcode

    from .conftest import SMALL_BETA

    joints = body_model.rest_joints(np.array([SMALL_BETA]))[0].detach().double().numpy()
    m = measure(small_body.rest_vertices, body_model.faces, joints)
    spec = to_garmentcode(build_pattern({"type": "skirt", "style": "pencil", "ease": 0.25, "waist_ease": 0.1}, m), nominal_landmarks(m),
                          extension=False)
    for p in spec["pattern"]["panels"].values():
        p.pop("label", None)
        for e in p["edges"]:
            e.pop("label", None)
    path = tmp_path / "skirt.json"
    path.write_text(json.dumps(spec))
    return path, joints


@pytest.mark.slow  # 20 s, two drapes (the default suite's 15-minute bar)
def test_an_unlabelled_imported_skirt_hangs_from_its_waist(tmp_path, small_body, body_model):
    from model.body.spaces import POSE_JOINTS
    from pipeline.patterns import imported_box_mesh, landmarks_from_joints
    from pipeline.patterns.stage import PatternsConfig
    from pipeline.sim import drape

    path, joints = _unlabelled_skirt_file(tmp_path, small_body, body_model)
    _, box, info = imported_box_mesh(path, small_body.rest_vertices, small_body.faces,
                                     landmarks_from_joints(POSE_JOINTS, joints), PatternsConfig(edge_length=0.03))
    assert info["waist_edges"], info  # the importer found the waist
    t = QualityThresholds()
    held = drape(box, small_body, DrapeConfig())
    cfg = DrapeConfig()
    loose = dataclasses.replace(cfg, pins=dataclasses.replace(cfg.pins, labels=(), hold_labels=()))
    fell = drape(box, small_body, loose)
    # measured: 4.3 cm held, 17 cm without the hold (a loose waist slides down over the hips)
    assert held.failure is None and held.metrics["drop"] < t.max_drop / 2, held.metrics
    assert fell.metrics["drop"] > 3 * held.metrics["drop"] and fell.metrics["drop"] > t.max_drop / 2, \
        (held.metrics["drop"], fell.metrics["drop"])
