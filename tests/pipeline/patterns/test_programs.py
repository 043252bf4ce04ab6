"""Garment programs: every type builds and validates for sampled designs on both bodies, stitched
edges match, patterns scale with the body, designs document and validate their ranges."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.patterns import GARMENT_TYPES, GARMENTS, build_pattern, design_from_dict, sample_designs, validate_pattern
from pipeline.patterns.curves import panel_edge_lengths

from .conftest import LARGE, SMALL

N_PER_TYPE = 6


def test_at_least_nine_garment_types():
    assert len(GARMENT_TYPES) >= 9
    expected = {"tshirt", "longsleeve", "tank", "trousers", "shorts", "skirt", "dress", "jumpsuit", "jacket"}
    assert expected <= set(GARMENT_TYPES)


@pytest.mark.parametrize("garment", GARMENT_TYPES)
def test_sampled_designs_build_and_validate(garment, measurements):
    designs = sample_designs({"types": [garment], "count": N_PER_TYPE}, np.random.default_rng(7))
    for d in designs:
        p = build_pattern(d, measurements)
        validate_pattern(p)  # raises PatternError naming the panel/edge otherwise
        assert 2 <= len(p.panels) <= 12
        lengths = {q.name: panel_edge_lengths(q) for q in p.panels}
        for st in p.stitches:  # stitched edges match within 1%
            la, lb = lengths[st.a.panel][st.a.edge], lengths[st.b.panel][st.b.edge]
            assert abs(la - lb) <= 0.01 * max(la, lb), (d, st)


@pytest.mark.parametrize("garment", GARMENT_TYPES)
def test_every_field_is_documented_with_a_range(garment):
    cls = GARMENTS[garment][0]
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    for name, f in cls.describe().items():
        assert f.get("doc"), f"{garment}.{name} has no doc"
        assert ("range" in f) != ("choices" in f), f"{garment}.{name} needs a range or choices"
    with pytest.raises(TypeError):
        cls(0.5)  # keyword-only


def test_out_of_range_and_unknown_fields_raise():
    with pytest.raises(ValueError, match=r"tshirt.ease = 0.9 is outside \[0.02, 0.35\]"):
        design_from_dict({"type": "tshirt", "ease": 0.9})
    with pytest.raises(ValueError, match=r"skirt.style = 'kilt' is not one of"):
        design_from_dict({"type": "skirt", "style": "kilt"})
    with pytest.raises(ValueError, match="unknown design field"):
        design_from_dict({"type": "tshirt", "colour": "red"})
    with pytest.raises(ValueError, match="unknown garment type"):
        design_from_dict({"type": "cape"})
    with pytest.raises(ValueError, match="measurement 'neck' is missing"):
        build_pattern({"type": "tshirt"}, {k: v for k, v in SMALL.items() if k != "neck"})
    with pytest.raises(ValueError, match="implausible"):
        build_pattern({"type": "tshirt"}, {**SMALL, "chest": 82.0})  # centimetres by mistake


def test_design_dict_roundtrip():
    for d in sample_designs({"types": "all", "count": 18}, np.random.default_rng(3)):
        assert design_from_dict(d.to_dict()) == d


def _edge_len_by_label(p, panel, label):
    q = p.panel(panel)
    return sum(L for L, e in zip(panel_edge_lengths(q), q.edges) if e.label == label)


@pytest.mark.parametrize("style", ["pencil", "aline", "circle"])
def test_same_design_scales_with_the_body(style):
    d = {"type": "skirt", "style": style, "length": 0.5}
    small, large = build_pattern(d, SMALL), build_pattern(d, LARGE)
    ws, wl = _edge_len_by_label(small, "skirt_front", "waist"), _edge_len_by_label(large, "skirt_front", "waist")
    assert wl / ws == pytest.approx(LARGE["waist"] / SMALL["waist"], rel=1e-6)  # waist width follows the waist
    hs = _edge_len_by_label(small, "skirt_front", "side")
    hl = _edge_len_by_label(large, "skirt_front", "side")
    assert hl > hs  # longer on the taller body


def test_trousers_and_tops_follow_their_measurements():
    ts, tl = build_pattern({"type": "trousers"}, SMALL), build_pattern({"type": "trousers"}, LARGE)
    ratio = _edge_len_by_label(tl, "front_l", "inseam") / _edge_len_by_label(ts, "front_l", "inseam")
    assert ratio == pytest.approx(LARGE["inseam"] / SMALL["inseam"], rel=0.05)
    a, b = build_pattern({"type": "tshirt"}, SMALL), build_pattern({"type": "tshirt"}, LARGE)
    assert _edge_len_by_label(b, "front", "hem") / _edge_len_by_label(a, "front", "hem") == pytest.approx(
        LARGE["hips"] / SMALL["hips"], rel=0.15)
    for p in (a, b):  # the two sleeve-cap halves fit the two armholes of the front
        assert _edge_len_by_label(p, "sleeve_l", "armhole") == pytest.approx(
            _edge_len_by_label(p, "front", "armhole"), rel=0.01)
