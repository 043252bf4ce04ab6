"""Pattern model (JSON, mirroring) and validation errors that name the panel and edge."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.patterns import (Edge, EdgeRef, Panel, Pattern, PatternError, Placement, Stitch, ValidationConfig,
                               build_pattern, validate_pattern)
from pipeline.patterns.curves import edge_length, panel_area, panel_edge_lengths
from pipeline.patterns.ops import mirror_panel

from .conftest import SMALL


def square(name, s=0.3, label="side"):
    """A counter-clockwise square of side s."""
    return Panel(name, vertices=((0, 0), (s, 0), (s, s), (0, s)),
                 edges=(Edge(label="hem"), Edge(label=label), Edge(label="waist"), Edge(label=label)))


def two_squares() -> Pattern:
    return Pattern("squares", panels=(square("a"), square("b")),
                   stitches=(Stitch(EdgeRef("a", 1), EdgeRef("b", 3)), Stitch(EdgeRef("a", 3), EdgeRef("b", 1))))


def test_json_roundtrip_is_exact():
    p = build_pattern({"type": "dress", "skirt_style": "circle", "sleeves": True}, SMALL)
    text = p.to_json()
    q = Pattern.from_json(text)
    assert q == p
    assert json.loads(q.to_json()) == json.loads(text)


def test_mirror_keeps_orientation_lengths_and_maps_edges():
    p = build_pattern({"type": "tshirt"}, SMALL).panel("sleeve_l")
    m, idx = mirror_panel(p)
    assert m.name == "sleeve_r" and m.placement.frame == "arm_r" and m.placement.anchor == "shoulder_r"
    assert panel_area(m) == pytest.approx(panel_area(p)) and panel_area(m) > 0
    np.testing.assert_allclose(panel_edge_lengths(m)[idx], panel_edge_lengths(p), rtol=1e-9)
    assert [m.edges[idx[i]].label for i in range(len(p.edges))] == [e.label for e in p.edges]


def test_valid_pattern_passes():
    validate_pattern(two_squares())


def test_self_intersecting_outline_names_panel_and_edges():
    bowtie = Panel("bow", vertices=((0, 0), (0.3, 0.3), (0.3, 0), (0, 0.3)), edges=(Edge(),) * 4)
    with pytest.raises(PatternError, match=r"panel 'bow'.*self-intersecting.*edge 0.*intersects edge 2") as e:
        validate_pattern(Pattern("p", panels=(bowtie,)))
    assert ("bow", 0) in [(p, ed) for p, ed, _ in e.value.issues]


def test_self_intersecting_curve_is_found():
    loop = Edge("cubic", ((0.2, -0.4), (0.1, -0.4)), "hem")  # dips through the bottom edge
    p = Panel("c", vertices=((0, 0), (0.3, 0), (0.3, 0.3), (0, 0.3)), edges=(Edge(), Edge(), loop, Edge()))
    with pytest.raises(PatternError, match=r"panel 'c'.*self-intersecting.*edge 2 \(hem\)"):
        validate_pattern(Pattern("p", panels=(p,)))


def test_stitch_to_missing_edge_and_panel():
    bad = Pattern("p", panels=(square("a"), square("b")),
                  stitches=(Stitch(EdgeRef("a", 1), EdgeRef("b", 7)), Stitch(EdgeRef("a", 3), EdgeRef("zz", 1))))
    with pytest.raises(PatternError) as e:
        validate_pattern(bad)
    msg = str(e.value)
    assert "panel 'b' has no edge 7" in msg and "missing panel 'zz'" in msg
    assert {("b", 7), ("zz", 1)} <= {(p, ed) for p, ed, _ in e.value.issues}


def test_zero_length_edge_is_named():
    p = Panel("z", vertices=((0, 0), (0.3, 0), (0.3, 0.3), (0.3, 0.3)), edges=(Edge(), Edge(), Edge(label="collar"), Edge()))
    with pytest.raises(PatternError, match=r"panel 'z' edge 2 \(collar\): zero-length edge"):
        validate_pattern(Pattern("p", panels=(p,)))


def test_stitched_lengths_must_match_within_tolerance():
    taller = Panel("b", vertices=((0, 0), (0.3, 0), (0.3, 0.31), (0, 0.31)), edges=square("b").edges)
    shifted = Pattern("s", panels=(square("a"), taller), stitches=two_squares().stitches)
    with pytest.raises(PatternError, match=r"stitch 0: panel 'a' edge 1 \(side\) is 0.3000 m but panel 'b' "
                                           r"edge 3 \(side\) is 0.3100 m \(3.2% apart, more than 1%\)"):
        validate_pattern(shifted)
    validate_pattern(shifted, ValidationConfig(length_tol=0.05))  # configurable


def test_edge_sewn_twice_is_an_error():
    p = Pattern("p", panels=(square("a"), square("b")),
                stitches=(Stitch(EdgeRef("a", 1), EdgeRef("b", 3)), Stitch(EdgeRef("a", 1), EdgeRef("b", 1))))
    with pytest.raises(PatternError, match=r"stitch 1: panel 'a' edge 1 \(side\) is already sewn by stitch 0"):
        validate_pattern(p)


def test_bad_edge_definitions_raise():
    with pytest.raises(PatternError, match="unknown edge kind"):
        Edge("spline")
    with pytest.raises(PatternError, match="takes 2 control"):
        Edge("cubic", ((0, 0),))
    with pytest.raises(PatternError, match="4 vertices but 3 edges"):
        Panel("q", vertices=((0, 0), (1, 0), (1, 1), (0, 1)), edges=(Edge(),) * 3)


def test_arc_length_of_a_semicircle():
    e = Edge("arc", ((0.0, -1.0),))
    assert edge_length((-1.0, 0.0), (1.0, 0.0), e) == pytest.approx(np.pi, rel=1e-5)
    assert Placement().frame == "body"
