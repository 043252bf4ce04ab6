"""Imported GarmentCode patterns on real Anny bodies: clockwise panels, eased seams, sub-millimetre
edges and foreign body frames (soles at 0, cm, Y up; the 2021 templates' SMPL frame) must reach a
box mesh that wraps the right body part, starts outside the body and closes its seams; the wrap
gate rejects misplaced panels. Test files are written here (gc_files.py)."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import igl

from pipeline.patterns import (  # noqa: E402
    GARMENT_TYPES,
    PatternError,
    ValidationConfig,
    build_box_mesh,
    build_pattern,
    complete_landmarks,
    nominal_landmarks,
    read_garmentcode,
    sample_designs,
    validate_pattern,
)
from pipeline.patterns.curves import panel_area  # noqa: E402
from pipeline.patterns.frames import panel_transform  # noqa: E402
from pipeline.patterns.gc_frame import map_onto_body  # noqa: E402
from pipeline.patterns.layout import panel_parts, placed_outline  # noqa: E402
from pipeline.patterns.wrapgate import wrap_issues  # noqa: E402

from .gc_files import gc_spec, mirror_panel, reverse_panel, split_edge, stretch_edge, template_2021_tee  # noqa: E402


def _write(tmp_path, spec, name="garment_specification.json"):
    path = tmp_path / name
    path.write_text(json.dumps(spec))
    return path


def _joined_corners(pattern, st, lm=None):
    """The 3-D corner pairs a stitch joins (rounded to 0.1 mm), as a set."""
    ends = []
    for side in (st.a, st.b):
        p = pattern.panel(side.panel)
        Q, T = panel_transform(p.placement, lm)
        ends.append([tuple(np.round(T + Q @ np.array([*v, 0.0]), 4)) for v in p.edge_endpoints(side.edge)])
    (a0, a1), (b0, b1) = ends
    return {(a0, b1), (a1, b0)} if st.reversed else {(a0, b0), (a1, b1)}


def _dress(pattern, body):
    """Map onto the body, build the box mesh; (mapped pattern, box, info)."""
    v, f, lm, _ = body
    mapped, info = map_onto_body(pattern, lm)
    return mapped, build_box_mesh(mapped, v, f, lm), info


def _assert_usable(pattern, box, body):
    """Starts outside the body, wraps every panel's part, equal vertex counts across every seam."""
    v, f, lm, _ = body
    w = igl.fast_winding_number(v, f, box.vertices)
    assert (w < 0.5).all(), f"{(w >= 0.5).sum()} vertices start inside the body"
    reasons, metrics = wrap_issues(pattern, box, lm)
    assert reasons == [] and metrics["wrap_min_inside"] >= 0.9
    for k, st in enumerate(pattern.stitches):
        P = box.stitch_pairs[box.stitch_id == k]
        onedge = (box.edge_label >= 0)
        assert len(P) >= 2 and onedge[P].all(), st  # every pair joins two outline vertices
        assert len(np.unique(P[:, 0])) == len(np.unique(P[:, 1])) == len(P)


def test_clockwise_panels_are_normalised_without_moving_them(anny_bodies, tmp_path):
    """A GarmentCode-style mirrored back (clockwise, rotated 180 deg) and a sleeve traced the
    other way (clockwise, placed outwards) come out counter-clockwise with u x v away from the
    body, every 3-D point and every seam's 3-D corners where the file had them."""
    m = anny_bodies["mean"][3]
    original = build_pattern({"type": "tshirt"}, m)
    spec = gc_spec({"type": "tshirt"}, m)
    mirror_panel(spec, "back")
    reverse_panel(spec, "sleeve_r")
    assert panel_area(read_garmentcode(_write(tmp_path, gc_spec({"type": "tshirt"}, m))).panel("back")) > 0
    p = read_garmentcode(_write(tmp_path, spec))
    fixes = " ".join(p.meta["import_fixes"])
    assert "'back': mirrored" in fixes and "'sleeve_r': edge loop reversed" in fixes
    lm0 = nominal_landmarks(m)
    for a in original.panels:
        b = p.panel(a.name)
        assert panel_area(b) > 0
        Qa, _ = panel_transform(a.placement, lm0)
        Qb, _ = panel_transform(b.placement, None)
        np.testing.assert_allclose(Qb[:, 2], Qa[:, 2], atol=1e-9)   # the same outward normal
        pa, pb = placed_outline(a, lm0, 4), placed_outline(b, None, 4)
        gap = np.linalg.norm(pa[:, None] - pb[None], axis=2).min(1).max()
        assert gap < 1e-6, a.name                                   # the same 3-D outline
    for sa, sb in zip(original.stitches, p.stitches):
        assert _joined_corners(original, sa, lm0) == _joined_corners(p, sb)
    validate_pattern(p)  # strict: every seam still pairs the right (equal) edges


def test_sub_millimetre_edge_is_merged_and_stitches_follow(anny_bodies, tmp_path):
    m = anny_bodies["mean"][3]
    spec = gc_spec({"type": "tshirt"}, m)
    n_front = len(spec["pattern"]["panels"]["front"]["edges"])
    split_edge(spec, "front", 0, tiny_cm=0.05)           # a 0.5 mm edge after the hem's first edge
    mirror_panel(spec, "back")
    p = read_garmentcode(_write(tmp_path, spec))
    assert any("0.50 mm edge merged" in f for f in p.meta["import_fixes"])
    assert len(p.panel("front").edges) == n_front
    validate_pattern(p)  # strict lengths: the front's later edges were renumbered in every stitch
    mapped, box, _ = _dress(p, anny_bodies["mean"])
    _assert_usable(mapped, box, anny_bodies["mean"])


def test_eased_seams_pass_for_imports_and_spread_along_the_seam(anny_bodies, tmp_path):
    """A side seam 20% longer on one side: drafted rules reject it, the import rules take it, and
    the box mesh spreads the difference evenly (equal vertex counts, spacing ratio 1.2)."""
    m = anny_bodies["mean"][3]
    spec = gc_spec({"type": "skirt", "style": "pencil"}, m)
    st = next(s for s in spec["pattern"]["stitches"] if {s[0]["panel"], s[1]["panel"]} == {"skirt_front", "skirt_back"})
    stretch_edge(spec, st[0]["panel"], st[0]["edge"], 1.2)
    p = read_garmentcode(_write(tmp_path, spec))
    with pytest.raises(PatternError, match=r"garment_specification.json' is invalid.*16\.7% apart"):
        validate_pattern(p, source=str(tmp_path / "garment_specification.json"))
    validate_pattern(p, ValidationConfig(imported=True))
    mapped, box, _ = _dress(p, anny_bodies["mean"])
    _assert_usable(mapped, box, anny_bodies["mean"])
    k = spec["pattern"]["stitches"].index(st)  # stitches keep the file's order
    P = box.stitch_pairs[box.stitch_id == k]
    da = np.linalg.norm(np.diff(box.rest_uv[P[:, 0]], axis=0), axis=1)
    db = np.linalg.norm(np.diff(box.rest_uv[P[:, 1]], axis=0), axis=1)
    assert da.sum() / db.sum() == pytest.approx(1.2, rel=0.01)
    np.testing.assert_allclose(da / db, 1.2, rtol=0.03)   # evenly spread, not bunched at one end


@pytest.mark.parametrize("design, part", [({"type": "tshirt"}, {"front": "torso", "sleeve_l": "arm_l"}),
                                          ({"type": "trousers"}, {"front_l": "leg_l", "back_r": "leg_r"})])
def test_soles_at_zero_frame_is_mapped_onto_the_body(anny_bodies, tmp_path, design, part):
    """GarmentCode's frame (cm, Y up, soles at 0) is ~0.8 m above Anny's pelvis origin: unmapped,
    the wrap gate rejects it; mapped, the garment's top lands on the neck base (tops) or waist."""
    body = anny_bodies["heavy"]
    v, f, lm, m = body
    spec = gc_spec(design, anny_bodies["mean"][3])     # made for another body than it is dressed on
    mirror_panel(spec, next(n for n in spec["pattern"]["panels"] if n.startswith("back")))
    p = read_garmentcode(_write(tmp_path, spec))
    assert {k: panel_parts(p)[k] for k in part} == part
    reasons, _ = wrap_issues(p, build_box_mesh(p, v, f, lm), lm)
    assert reasons and "is not around its body part" in reasons[0]
    mapped, box, info = _dress(p, body)
    key = "neck_base" if design["type"] == "tshirt" else "waist"
    assert info["source_top_z"] == pytest.approx(nominal_landmarks(anny_bodies["mean"][3])[key][2], abs=0.05)
    target = complete_landmarks(lm)[key][2]
    assert info["source_top_z"] - target > 0.4          # unmapped, it floated far above its place
    torso = [placed_outline(q)[:, 2].max() for q in mapped.panels if not panel_parts(mapped)[q.name].startswith("arm")]
    assert max(torso) == pytest.approx(target, abs=0.005)
    _assert_usable(mapped, box, body)


def test_2021_template_tee_lands_on_the_body(anny_bodies, tmp_path):
    body = anny_bodies["mean"]
    v, f, lm, _ = body
    p = read_garmentcode(_write(tmp_path, template_2021_tee(), "tee.json"))
    assert p.name == "tee"
    fixes = " ".join(p.meta["import_fixes"])
    assert "'back': mirrored" in fixes and "'lbsleeve': mirrored" in fixes
    parts = panel_parts(p)
    assert (parts["front"], parts["back"], parts["lfsleeve"], parts["rbsleeve"]) == ("torso", "torso", "arm_l", "arm_r")
    validate_pattern(p)
    mapped, box, info = _dress(p, body)
    assert info["source_kind"] == "upper"
    assert info["frame_shift"][2] == pytest.approx(complete_landmarks(lm)["neck_base"][2] - 0.29, abs=1e-3)  # info is rounded
    _assert_usable(mapped, box, body)
    lmc = complete_landmarks(lm)
    arm = (lmc["wrist_l"] - lmc["shoulder_l"]) / np.linalg.norm(lmc["wrist_l"] - lmc["shoulder_l"])
    sl = placed_outline(mapped.panel("lfsleeve")).mean(0) - lmc["shoulder_l"]
    assert sl @ arm / np.linalg.norm(sl) > 0.9          # the T-pose sleeve now follows the A-pose arm


def test_wrap_gate_rejects_misplaced_panels(anny_bodies, tmp_path):
    body = anny_bodies["mean"]
    v, f, lm, m = body
    mapped, box, _ = _dress(read_garmentcode(_write(tmp_path, gc_spec({"type": "tshirt"}, m))), body)
    assert wrap_issues(mapped, box, lm)[0] == []

    def moved(pattern, names, dz=0.0, dx=0.0):
        return dataclasses.replace(pattern, panels=tuple(
            dataclasses.replace(q, placement=dataclasses.replace(
                q.placement, translation=tuple(np.add(q.placement.translation, (dx, 0.0, dz)))))
            if q.name in names else q for q in pattern.panels))

    up = moved(mapped, mapped.panel_names, dz=0.8)
    reasons, metrics = wrap_issues(up, build_box_mesh(up, v, f, lm), lm)
    assert any(r.startswith("panel 'front' is not around its body part (torso): only") for r in reasons)
    assert metrics["wrap_min_inside"] < 0.5
    swapped = moved(mapped, {"sleeve_l"}, dx=-0.9)       # the left sleeve over on the right arm
    reasons, metrics = wrap_issues(swapped, build_box_mesh(swapped, v, f, lm), lm)
    assert {r.split("'")[1] for r in reasons} == {"sleeve_l"}      # only the moved panel is named
    assert "panel 'sleeve_l' is not around its body part (arm_l): only 0% of its vertices" in reasons[0]
    assert metrics["wrap_worst_panel"] == "sleeve_l"


@pytest.mark.parametrize("garment", GARMENT_TYPES)
def test_own_programs_pass_the_wrap_gate(anny_bodies, garment):
    for i, d in enumerate(sample_designs({"types": [garment], "count": 2}, np.random.default_rng(5))):
        v, f, lm, m = anny_bodies[("mean", "heavy")[i]]
        p = build_pattern(d, m)
        reasons, metrics = wrap_issues(p, build_box_mesh(p, v, f, lm), lm)
        assert reasons == [], (d, reasons)
        assert metrics["wrap_min_inside"] >= 0.9 and metrics["wrap_min_facing"] >= 0.5


def test_import_errors_name_the_file_and_field(tmp_path):
    spec = template_2021_tee()
    spec["pattern"]["panels"]["front"]["edges"][1]["endpoints"] = [2, 9]
    path = _write(tmp_path, spec, "broken_tee.json")
    with pytest.raises(PatternError) as e:
        read_garmentcode(path)
    msg = str(e.value)
    assert msg.startswith(f"GarmentCode file '{path}': panel 'front' edge 1: endpoints must be")
    assert "[pattern.panels['front'].edges[1]]" in msg
    spec = template_2021_tee()
    spec["pattern"]["stitches"][0]["to"]["edge"] = 42
    with pytest.raises(PatternError, match=r"broken_tee.json': stitch 0: panel 'back' has no edge 42 "
                                           r"\(it has edges 0..7\) \[pattern.stitches\[0\]\]"):
        read_garmentcode(_write(tmp_path, spec, "broken_tee.json"))
