"""The `patterns` stage through the engine: real bodies, made-to-measure patterns, box meshes."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeline.dag import RunOptions, WorkflowError, load_workflow, run_workflow
from pipeline.patterns import BoxMesh, Pattern, write_garmentcode
from pipeline.patterns.curves import edge_length
from tests.workflows import write_workflow

BODIES = 'mode = "explicit"\npreview = false\n' \
         '[[stages.bodies.bodies]]\nshape = { height = 0.3, weight = 0.3, age = 0.7 }\n' \
         '[[stages.bodies.bodies]]\nshape = { height = 0.6, weight = 0.7, age = 0.7 }\n'


def write_wf(folder: Path, patterns: str) -> Path:
    return write_workflow(folder, f"[stages.bodies]\n{BODIES}\n[stages.patterns]\n{patterns}")


def by_sample(root: Path, stage: str) -> dict[str, Path]:
    out = {}
    for d in (root / stage).iterdir():
        if (d / "manifest.json").is_file():
            out[json.loads((d / "manifest.json").read_text())["sample_id"]] = d
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("patterns")
    wf = write_wf(folder, 'count = 1\ntypes = ["shorts"]\n'
                          'designs = [{ type = "tshirt" }, { type = "skirt", style = "pencil" }]\n')
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=2))
    return folder, report


def test_every_design_on_every_body_with_outputs(run):
    folder, report = run
    assert report["stages"]["patterns"]["ok"] == 6, report["problems"]
    arts = by_sample(folder / "store", "patterns")
    assert sorted(arts) == sorted(f"{d}__body000{b}" for d in ("d000", "x000", "x001") for b in (0, 1))
    for d in arts.values():
        m = json.loads((d / "manifest.json").read_text())["metrics"]
        assert m["inside_body"] == 0 and m["min_angle_deg"] >= 20
        box = BoxMesh.read_npz(d / "box_mesh.npz")
        assert len(box.vertices) == m["vertices"] and box.stitch_pairs.max() < len(box.vertices)
        Pattern.from_json((d / "pattern.json").read_text())
        assert (d / "pattern.svg").read_text().startswith("<svg") or "<svg" in (d / "pattern.svg").read_text()[:200]
        assert (d / "pattern.png").stat().st_size > 2000


def test_the_same_design_is_made_to_measure_per_body(run):
    folder, _ = run
    arts = by_sample(folder / "store", "patterns")
    small, large = arts["d000__body0000"], arts["d000__body0001"]
    assert (small / "design.json").read_text() == (large / "design.json").read_text()
    assert json.loads((small / "design.json").read_text())["type"] == "shorts"

    def waist_width(d: Path) -> float:
        pattern = Pattern.from_json((d / "pattern.json").read_text())
        return sum(edge_length(*panel.edge_endpoints(i), e) for panel in pattern.panels
                   for i, e in enumerate(panel.edges) if e.label == "waist")

    assert waist_width(large) > 1.1 * waist_width(small)


def test_garmentcode_file_goes_through_the_same_path(run, tmp_path):
    folder, _ = run
    src = by_sample(folder / "store", "patterns")["x001__body0000"]
    gc_file = tmp_path / "my_skirt.json"
    write_garmentcode(Pattern.from_json((src / "pattern.json").read_text()), gc_file)
    wf = write_wf(tmp_path, f'count = 0\ngarmentcode = ["{gc_file}"]\nbodies_per_design = 1\n')
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    assert report["stages"]["patterns"]["ok"] == 1, report["problems"]
    (art,) = by_sample(tmp_path / "store", "patterns").values()
    assert json.loads((art / "design.json").read_text()) == {"type": "garmentcode", "file": "my_skirt.json"}
    # the key follows the file's content: an edited file is new work
    key_before = load_workflow(wf)
    from pipeline.dag.plan import make_plan
    k1 = make_plan(key_before).samples["patterns"][0].key
    gc_file.write_text(gc_file.read_text().replace('"units_in_meter": 100', '"units_in_meter": 100.0'))
    k2 = make_plan(load_workflow(wf)).samples["patterns"][0].key
    assert k1 != k2


@pytest.mark.parametrize("block, message", [
    ('types = ["toga"]\n', "toga"),
    ('designs = [{ type = "skirt", style = "tutu" }]\n', "designs[0]"),
    ('garmentcode = ["nope.json"]\n', "no such file"),
    ('params = { ease = [5.0, 9.0] }\n', "ease"),
])
def test_bad_pattern_blocks_are_named(tmp_path, block, message):
    with pytest.raises(WorkflowError) as info:
        load_workflow(write_wf(tmp_path, block))
    assert "stages.patterns" in str(info.value) and message in str(info.value), str(info.value)
