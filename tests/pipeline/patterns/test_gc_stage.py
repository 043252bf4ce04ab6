"""A pure GarmentCode file (cm, Y up, soles at 0, clockwise back, no extension block, no labels)
through the `patterns` stage: mapped onto each body, its waist labelled, gated, and reported with
the frame, waist and wrap metrics."""
from __future__ import annotations

import json

import pytest

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.patterns import build_pattern

from .gc_files import mirror_panel
from .test_patterns_stage import by_sample, write_wf


@pytest.mark.slow  # 11 s; test_patterns_stage's GarmentCode file takes the same path by default
def test_pure_garmentcode_file_is_mapped_and_gated(tmp_path):
    from pipeline.patterns import nominal_landmarks, to_garmentcode

    from .conftest import SMALL

    spec = to_garmentcode(build_pattern({"type": "skirt", "style": "pencil"}, SMALL), nominal_landmarks(SMALL),
                          extension=False)
    mirror_panel(spec, "skirt_back")
    for panel in spec["pattern"]["panels"].values():  # as GarmentCode's templates come: no waist label
        for e in panel["edges"]:
            e.pop("label", None)
    spec["pattern"]["stitches"][0][0]["edge"] = 99
    broken = tmp_path / "broken_skirt.json"
    broken.write_text(json.dumps(spec))
    spec["pattern"]["stitches"][0][0]["edge"] = 1
    good = tmp_path / "pure_skirt.json"
    good.write_text(json.dumps(spec))
    wf = write_wf(tmp_path, f'count = 0\ngarmentcode = ["{good}"]\n')
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    assert report["stages"]["patterns"]["ok"] == 2, report["problems"]
    for art in by_sample(tmp_path / "store", "patterns").values():
        m = json.loads((art / "manifest.json").read_text())["metrics"]
        assert m["frame_kind"] == "lower" and m["frame_shift"][2] < -0.5   # from soles-at-0 down onto the body
        assert m["wrap_min_inside"] >= 0.9 and m["wrap_min_facing"] >= 0.5 and m["inside_body"] == 0
        assert m["import_fixes"] == 3 and m["waist_edges"] == 2           # the mirrored back, two waist edges
    from pipeline.patterns import PatternError, read_garmentcode
    try:
        read_garmentcode(broken)
    except PatternError as e:
        assert str(e).startswith(f"GarmentCode file '{broken}': stitch 0: panel 'skirt_front' has no edge 99")
    else:
        raise AssertionError("the broken file was read")
