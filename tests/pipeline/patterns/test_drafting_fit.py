"""Drafting from the body: on real Anny bodies at the extremes of the shape space, a default
garment's neckline and armholes are at least as long as a cloth ring touching the body at the
neck base and the arm root (measured on the mesh, the simulator's cloth offset included) plus the
design's ease, so the drape need not stretch them over the body."""
from __future__ import annotations

import numpy as np
import pytest

# (gender, age, muscle, weight, height, proportions): both genders at light/heavy and short/tall
EXTREMES = [[g, 0.5, 0.5, w, h, 0.5] for g in (0.0, 1.0) for w in (0.1, 0.9) for h in (0.1, 0.8)]


@pytest.fixture(scope="module")
def extreme_bodies(body_model):
    from model.body.measure import measure

    model = body_model
    index = {n: i for i, n in enumerate(model.joint_names)}
    out = []
    for beta in EXTREMES:
        rest = model.rest(np.array([beta]))
        v = rest.rest_vertices[0].detach().double().numpy()
        j = rest.rest_joints[0].detach().double().numpy()
        named = {n: j[index[n]] for n in ("neck", "head", "left_shoulder", "left_elbow")}
        out.append((beta, v, np.asarray(model.faces), named, measure(v, model.faces, j)))
    return out


def _neck_base_girth(v, faces, neck, head) -> float:
    """Girth (m) of the section through the neck joint, normal to the neck axis."""
    from model.body.slicing import girth

    axis = (head - neck) / np.linalg.norm(head - neck)
    return girth(v, faces, neck, axis)


def _opening_lengths(pattern) -> tuple[float, float]:
    """(neckline length, left armhole length) of a bodice pattern (m)."""
    from pipeline.patterns.programs.common import edge_len

    panels = {p.name: p for p in pattern.panels}
    collar = sum(edge_len(p, i) for p in pattern.panels for i, e in enumerate(p.edges) if e.label == "collar")
    armhole = 0.0
    for st in pattern.stitches:  # the left sleeve's cap is sewn to the left armhole
        for a, b in ((st.a, st.b), (st.b, st.a)):
            if b.panel == "sleeve_l" and panels[a.panel].edges[a.edge].label == "armhole":
                armhole += edge_len(panels[a.panel], a.edge)
    return collar, armhole


def _arm_root_girth(v, faces, shoulder, elbow, chest) -> float:
    """The arm's girth where its section first separates from the torso (from the shoulder)."""
    from model.body.slicing import girth

    for t in np.linspace(0.1, 0.6, 26):
        g = girth(v, faces, shoulder + t * (elbow - shoulder), elbow - shoulder)
        if np.isfinite(g) and g < 0.5 * chest:
            return g
    return float("nan")


@pytest.mark.parametrize("garment", ["tshirt", "dress"])
def test_openings_fit_the_body_at_the_extremes(extreme_bodies, garment):
    """Neckline >= worn neck-base girth x (1 + neck_ease) and armhole >= worn arm-root girth x
    (1 + sleeve_ease), both girths measured here on the mesh, for the design's default eases."""
    from pipeline.patterns import build_pattern, design_from_dict
    from pipeline.patterns.programs.common import worn

    design = design_from_dict({"type": garment})
    for beta, v, faces, joints, m in extreme_bodies:
        collar, armhole = _opening_lengths(build_pattern(design, m))
        neck = worn(_neck_base_girth(v, faces, joints["neck"], joints["head"])) * (1 + design.neck_ease)
        root = _arm_root_girth(v, faces, joints["left_shoulder"], joints["left_elbow"], m["chest"])
        arm = worn(root) * (1 + design.sleeve_ease)
        assert collar >= neck - 1e-4, f"body {beta}: neckline {collar:.3f} m < {neck:.3f} m"
        assert armhole >= arm - 1e-4, f"body {beta}: armhole {armhole:.3f} m < {arm:.3f} m"


def test_estimated_openings_without_the_optional_measurements(extreme_bodies):
    """A measurement dict from another tool (the eight keys only) still drafts a neckline from an
    estimated neck base, at least 1.25x its narrowest neck girth worn."""
    from pipeline.patterns import MEASUREMENT_KEYS, build_pattern
    from pipeline.patterns.programs.common import worn

    _, _, _, _, m = extreme_bodies[0]
    collar, _ = _opening_lengths(build_pattern({"type": "tshirt"}, {k: m[k] for k in MEASUREMENT_KEYS}))
    assert collar >= worn(1.25 * m["neck"]) * 1.05 - 1e-4


def _crotch_seam_length(pattern) -> float:
    """Front + back crotch seam length of one leg (m)."""
    from pipeline.patterns.programs.common import edge_len

    return sum(edge_len(p, i) for p in pattern.panels if p.name in ("front_l", "back_l")
               for i, e in enumerate(p.edges) if e.label == "crotch")


@pytest.mark.parametrize("garment", ["trousers", "shorts"])
def test_crotch_seams_pass_under_the_body_at_the_extremes(extreme_bodies, garment):
    """The front and back crotch seams together are the body's measured crotch length plus half a
    turn at the cloth's offset (they must pass under the crotch, 7 mm off the skin); that length
    comes from a crotch at least the measured waist-to-crotch drop (plus 1.5 cm) deep, with
    extensions after the pattern-making rule (together the thigh minus half the hips plus 5 cm,
    the front's the smaller), not from wide flaps; the hem stays where the leg length puts it."""
    from pipeline.patterns import build_pattern, design_from_dict
    from pipeline.patterns.programs.common import CLOTH_OFFSET

    for beta, v, faces, joints, m in extreme_bodies:
        pattern = build_pattern({"type": garment}, m)
        length = _crotch_seam_length(pattern)
        assert length == pytest.approx(m["crotch_length"] + np.pi * CLOTH_OFFSET, abs=2e-3), f"body {beta}"
        depth = m["waist_height"] - m["inseam"] + 0.015      # 1.5 cm of ease below the crotch
        hem = depth + design_from_dict({"type": garment}).length * m["inseam"]
        ext = {}
        for name in ("front_l", "back_r"):
            p = pattern.panel(name)
            u = np.array([x for x, _ in p.vertices])
            crotch_v = min(y for _, y in p.vertices if y > -hem + 1e-6)  # the crotch point, not the hem
            assert -depth - 0.3 <= crotch_v <= -depth + 1e-6, f"body {beta} {name}"
            assert min(y for _, y in p.vertices) == pytest.approx(-hem, abs=1e-6), f"body {beta} {name}"
            a = m["hips"] * (1 + design_from_dict({"type": garment}).ease) / 8
            ext[name] = -u.min() - a
        assert 0 < ext["front_l"] < ext["back_r"], (beta, ext)
        rule = 0.6 * m["hips"] - m["hips"] / 2 + 0.05
        limit = 1.0 if garment == "trousers" else 1.5   # shorts may widen them where the inseam runs out
        assert sum(ext.values()) <= limit * rule + 1e-6, (beta, ext, rule)
