"""GarmentCode interchange: lossless export -> import, unit/axis conversion, both curvature
forms, the 2021 template format, and clear errors for malformed files."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from pipeline.patterns import (GARMENT_TYPES, PatternError, build_pattern, from_garmentcode, nominal_landmarks,
                               read_garmentcode, sample_designs, to_garmentcode, validate_pattern, write_garmentcode)
from pipeline.patterns.curves import panel_edge_lengths
from pipeline.patterns.frames import panel_transform

from .conftest import SMALL


def _flat(x, out, path=""):
    if isinstance(x, dict):
        for k, v in x.items():
            _flat(v, out, f"{path}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            _flat(v, out, f"{path}/{i}")
    else:
        out[path] = x
    return out


def _assert_same(a, b, tol=1e-12):
    fa, fb = _flat(a.to_dict(), {}), _flat(b.to_dict(), {})
    assert fa.keys() == fb.keys()
    for k in fa:
        if isinstance(fa[k], float):
            assert fb[k] == pytest.approx(fa[k], abs=tol), k
        else:
            assert fa[k] == fb[k], k


@pytest.mark.parametrize("garment", GARMENT_TYPES)
def test_export_then_import_is_lossless(garment, tmp_path):
    for d in sample_designs({"types": [garment], "count": 2}, np.random.default_rng(11)):
        p = build_pattern(d, SMALL)
        path = write_garmentcode(p, tmp_path / f"{garment}_specification.json")
        _assert_same(p, read_garmentcode(path))


def test_pure_garmentcode_export_keeps_3d_geometry():
    """Without our extension block the import has only GarmentCode's data (cm, Y up, Euler
    angles): every panel vertex must still land at the same 3-D point."""
    p = build_pattern({"type": "jacket"}, SMALL)
    spec = to_garmentcode(p, extension=False)
    assert "nabc" not in json.dumps(spec) and spec["properties"]["units_in_meter"] == 100
    q = from_garmentcode(spec)
    lm = nominal_landmarks(SMALL)
    for a, b in zip(p.panels, q.panels):
        Qa, Ta = panel_transform(a.placement, lm)
        Qb, Tb = panel_transform(b.placement, None)
        va = np.c_[np.asarray(a.vertices), np.zeros(len(a.vertices))]
        vb = np.c_[np.asarray(b.vertices), np.zeros(len(b.vertices))]
        np.testing.assert_allclose(va @ Qa.T + Ta, vb @ Qb.T + Tb, atol=1e-12)
        np.testing.assert_allclose(panel_edge_lengths(a), panel_edge_lengths(b), rtol=1e-9)
    validate_pattern(q)


def legacy_template():
    """A 2021-dataset style template (cm, Y up, no units key, [x, y] curvature, from/to stitches,
    design parameters), written here in code."""
    quad = {"endpoints": [1, 0], "curvature": [0.5, 0.2]}
    panel = lambda z: {"vertices": [[-20.0, 0.0], [20.0, 0.0], [30.0, -60.0], [-30.0, -60.0]],
                       "edges": [quad, {"endpoints": [0, 3]}, {"endpoints": [3, 2]}, {"endpoints": [2, 1]}],
                       "translation": [0.0, 100.0, z], "rotation": [0.0, 0.0, 0.0]}
    return {"properties": {"curvature_coords": "relative", "normalize_panel_translation": False},
            "pattern": {"panels": {"front": panel(30.0), "back": panel(-30.0)},
                        "stitches": [{"from": {"panel": "front", "edge": 1}, "to": {"panel": "back", "edge": 3}},
                                     {"from": {"panel": "front", "edge": 3}, "to": [{"panel": "back", "edge": 1}]}]},
            "parameters": {"length": {"value": 1, "range": [0.5, 2], "type": "length",
                                      "influence": [{"panel": "front", "edge_list": [{"id": 1, "direction": "end"}]}]}},
            "parameter_order": ["length"]}


def test_reads_the_2021_template_format():
    p = from_garmentcode(legacy_template())
    front = p.panel("front")
    assert front.vertices[0] == pytest.approx((0.2, 0.0))  # cm -> m, loop starts at edge 0's start
    assert front.edges[0].kind == "quadratic"
    # relative control (0.5, 0.2): halfway along (0.2,0)->(-0.2,0), 0.2 * 0.4 m to its left (down)
    assert front.edges[0].controls[0] == pytest.approx((0.0, -0.08))
    Q, T = panel_transform(front.placement, None)
    assert T == pytest.approx((0.0, -0.3, 1.0))  # GarmentCode z forward = our -y; y up = our z
    assert Q @ np.array([0, 0, 1.0]) == pytest.approx((0, -1, 0))  # the front panel faces forward
    # the back panel, counter-clockwise with rotation 0 behind the body, faced the body: it is
    # mirrored and its loop reversed (gc_fix), so its file edges 3 and 1 are our 0 and 2 and both
    # seams join start to start -- the same 3-D corners as in the file
    assert [(s.a.panel, s.a.edge, s.b.panel, s.b.edge, s.reversed) for s in p.stitches] == [
        ("front", 1, "back", 0, False), ("front", 3, "back", 2, False)]
    def corners(side):  # 3-D (x, z) of an edge's start and end
        Qs, Ts = panel_transform(p.panel(side.panel).placement, None)
        return [tuple(np.round((Ts + Qs @ np.array([*v, 0.0]))[[0, 2]], 9)) for v in p.panel(side.panel).edge_endpoints(side.edge)]

    st = p.stitches[0]
    (a0, a1), (b0, b1) = corners(st.a), corners(st.b)
    joined = {(a0, b1), (a1, b0)} if st.reversed else {(a0, b0), (a1, b1)}
    # in the file: front edge 1 (-0.2, 1) -> (-0.3, 0.4) sewn end-to-start to back edge 3 (0.3, 0.4) -> (0.2, 1)
    assert joined == {((-0.2, 1.0), (0.2, 1.0)), ((-0.3, 0.4), (0.3, 0.4))}
    assert Q @ np.array([0, 0, 1.0]) == pytest.approx((0, -1, 0))
    Qb, _ = panel_transform(p.panel("back").placement, None)
    assert Qb @ np.array([0, 0, 1.0]) == pytest.approx((0, 1, 0))  # the back now faces backwards
    assert p.meta["garmentcode"]["parameter_order"] == ["length"]
    validate_pattern(p)
    again = to_garmentcode(p, extension=False)  # design parameters travel back unchanged
    assert again["parameters"] == legacy_template()["parameters"]


def current_spec():
    """GarmentCode's current form: typed curvature (quadratic, cubic, circle), labels, a
    right_wrong stitch, edges listed out of loop order."""
    edges = [{"endpoints": [0, 1], "label": "hem"},
             {"endpoints": [2, 3], "curvature": {"type": "circle", "params": [30.0, 0, 1]}, "label": "waist"},
             {"endpoints": [1, 2], "curvature": {"type": "cubic", "params": [[0.3, 0.1], [0.7, -0.1]]}},
             {"endpoints": [3, 0], "curvature": {"type": "quadratic", "params": [[0.5, -0.1]]}}]
    panel = {"vertices": [[-25.0, -50.0], [25.0, -50.0], [20.0, 0.0], [-20.0, 0.0]], "edges": edges,
             "translation": [0, 90, 20], "rotation": [0, 180, 0], "label": "body"}
    return {"properties": {"curvature_coords": "relative", "units_in_meter": 100},
            "pattern": {"panels": {"a": copy.deepcopy(panel), "b": panel},
                        "stitches": [[{"panel": "a", "edge": 2}, {"panel": "b", "edge": 3}],
                                     [{"panel": "a", "edge": 3}, {"panel": "b", "edge": 2}, "right_wrong"]]}}


def test_reads_typed_curvature_labels_and_flags():
    p = from_garmentcode(current_spec())
    a = p.panel("a")
    assert [e.kind for e in a.edges] == ["line", "cubic", "arc", "quadratic"]  # reordered into a loop
    assert [e.label for e in a.edges] == ["hem", "", "waist", ""] and a.label == "body"
    assert a.edges[2].controls[0][1] == pytest.approx(0.3 - np.sqrt(0.05))  # right of going -x is +y
    # file edges 2 and 3 are our edges 1 and 3 after re-ordering
    assert [(s.a.edge, s.b.edge, s.reversed) for s in p.stitches] == [(1, 3, True), (3, 1, False)]
    np.testing.assert_allclose(panel_edge_lengths(a)[2], 0.6 * np.arcsin(0.4 / 0.6), rtol=1e-6)
    back = to_garmentcode(p, extension=False)
    assert back["pattern"]["stitches"][1][2] == "right_wrong"
    assert back["pattern"]["panels"]["a"]["edges"][2]["curvature"]["type"] == "circle"
    assert back["pattern"]["panels"]["a"]["edges"][2]["curvature"]["params"] == pytest.approx([30.0, 0, 1])


def _broken(path, value):
    spec = current_spec()
    node = spec
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return spec


@pytest.mark.parametrize("spec, match", [
    (_broken(["pattern", "panels", "a", "edges", 1, "endpoints"], [2, 9]), r"panel 'a' edge 1: endpoints must be"),
    (_broken(["pattern", "panels", "a", "edges", 3, "endpoints"], [1, 0]), r"panel 'a' edge 3: edges 2 and 3 both start"),
    (_broken(["pattern", "panels", "b", "edges", 2, "curvature"], {"type": "nurbs", "params": []}),
     r"panel 'b' edge 2: unknown curvature type 'nurbs'"),
    (_broken(["pattern", "panels", "b", "edges", 2, "curvature"], {"type": "cubic", "params": [[0.3, 0.1]]}),
     r"panel 'b' edge 2: cubic params must be 2"),
    (_broken(["pattern", "panels", "a", "vertices"], "nope"), r"panel 'a': vertices must be"),
    (_broken(["pattern", "stitches", 0, 1], {"panel": "b", "edge": 7}), r"stitch 0: panel 'b' has no edge 7"),
    (_broken(["pattern", "stitches", 0, 1], {"panel": "c", "edge": 0}), r"stitch 0: missing panel 'c'"),
    (_broken(["pattern", "stitches", 1, 2], "inside_out"), r"stitch 1: unknown stitch flag"),
    (_broken(["pattern", "panels"], {}), "non-empty"),
    ({"panels": {}}, "no 'pattern' block"),
])
def test_malformed_files_name_the_problem(spec, match):
    with pytest.raises(PatternError, match=match):
        from_garmentcode(spec)


def test_one_to_many_and_open_loops_are_rejected(tmp_path):
    t = legacy_template()
    t["pattern"]["stitches"][1]["to"].append({"panel": "back", "edge": 0})
    with pytest.raises(PatternError, match="1-to-many"):
        from_garmentcode(t)
    spec = current_spec()
    spec["pattern"]["panels"]["a"]["edges"].pop(0)
    with pytest.raises(PatternError, match=r"panel 'a' edge \d: no edge starts where edge \d ends"):
        from_garmentcode(spec)
    bad = tmp_path / "x.json"
    bad.write_text("{not json")
    with pytest.raises(PatternError, match="not JSON"):
        read_garmentcode(bad)
