"""Drafting from the body: on real Anny bodies at the extremes of the shape space, the default
T-shirt's neckline is at least as long as a cloth ring touching the body at the neck base
(measured on the mesh, the cloth offset of the simulator included), so the drape need not stretch
the collar over the neck."""
from __future__ import annotations

import numpy as np
import pytest

# (gender, age, muscle, weight, height, proportions): both genders at light/heavy and short/tall
EXTREMES = [[g, 0.5, 0.5, w, h, 0.5] for g in (0.0, 1.0) for w in (0.1, 0.9) for h in (0.1, 0.8)]


@pytest.fixture(scope="module")
def extreme_bodies():
    from model.body import BodyModel
    from model.body.measure import measure

    model = BodyModel()
    index = {n: i for i, n in enumerate(model.joint_names)}
    out = []
    for beta in EXTREMES:
        rest = model.rest(np.array([beta]))
        v = rest.rest_vertices[0].detach().double().numpy()
        j = rest.rest_joints[0].detach().double().numpy()
        out.append((beta, v, np.asarray(model.faces), j[index["neck"]], j[index["head"]], measure(v, model.faces, j)))
    return out


def _neck_base_girth(v, faces, neck, head) -> float:
    """Girth (m) of the section through the neck joint, normal to the neck axis."""
    from model.body.slicing import girth

    axis = (head - neck) / np.linalg.norm(head - neck)
    return girth(v, faces, neck, axis)


def _collar_length(pattern) -> float:
    from pipeline.patterns.programs.common import edge_len

    return sum(edge_len(p, i) for p in pattern.panels for i, e in enumerate(p.edges) if e.label == "collar")


@pytest.mark.xfail(strict=True, reason=(
    "known gap (issue 12): the neckline is drafted from the narrowest neck girth x 1.15, but on these "
    "bodies the neck base is 1.13-1.40x the narrowest girth (female bodies most); drafting needs a "
    "neck-base measurement. Measured: neckline 0.29-0.43 m vs worn neck-base girth 0.35-0.48 m"))
def test_default_tshirt_neckline_fits_the_neck_base(extreme_bodies):
    from pipeline.patterns import build_pattern
    from pipeline.patterns.programs.common import worn

    for beta, v, faces, neck, head, m in extreme_bodies:
        need = worn(_neck_base_girth(v, faces, neck, head))
        have = _collar_length(build_pattern({"type": "tshirt"}, {k: m[k] for k in (
            "height", "chest", "waist", "hips", "shoulder_width", "arm_length", "inseam", "neck")}))
        assert have >= need, f"body {beta}: neckline {have:.3f} m < worn neck-base girth {need:.3f} m"
