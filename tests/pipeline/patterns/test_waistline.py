"""Imported lower garments hang from their waist: a GarmentCode file of our own skirt or trousers
with every label stripped (as the 2021 templates come) gets exactly the edges our program labels
"waist"/"waistband" back, and its box mesh pins vertices only at its top; tops and dresses get
none; a file that labels its waist already is left as it is."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.patterns import build_pattern, imported_box_mesh, read_garmentcode
from pipeline.patterns.stage import PatternsConfig
from pipeline.patterns.waistline import PINNED_LABELS, boundary_loops, free_edges

from .gc_files import gc_spec

CFG = PatternsConfig(edge_length=0.02)  # the labels do not depend on it; coarse is quick


def _unlabelled(spec: dict) -> dict:
    """The file without any edge or panel label (what the 2021 templates look like)."""
    for p in spec["pattern"]["panels"].values():
        p.pop("label", None)
        for e in p["edges"]:
            e.pop("label", None)
    return spec


def _write(tmp_path, spec, name):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(spec))
    return path


def _pinned(box):
    ids = [box.label_names.index(x) for x in PINNED_LABELS if x in box.label_names]
    return np.isin(box.edge_label, ids)


@pytest.mark.parametrize("design, loops", [({"type": "skirt", "style": "pencil"}, 2),
                                           ({"type": "skirt", "style": "aline", "waistband": True}, 2),
                                           ({"type": "trousers", "waistband": True}, 3),
                                           ({"type": "shorts", "waistband": False}, 3)],
                         ids=["pencil", "aline-band", "trousers-band", "shorts"])
def test_unlabelled_lower_garment_gets_the_waist_our_program_drew(anny_bodies, tmp_path, design, loops):
    """Our program's unsewn waist / waistband-top edges come back (it also labels the garment's
    waist edges sewn under a band "waist"; nothing pins a seam that the band holds already)."""
    v, f, lm, m = anny_bodies["mean"]
    ours = build_pattern(design, m)
    free = set(free_edges(ours))
    expected = {(p.name, i, e.label) for p in ours.panels for i, e in enumerate(p.edges)
                if e.label in PINNED_LABELS and (p.name, i) in free}
    path = _write(tmp_path, _unlabelled(gc_spec(design, m)), "garment")
    assert not any(e.label for p in read_garmentcode(path).panels for e in p.edges)
    pattern, box, info = imported_box_mesh(path, v, f, lm, CFG)
    assert {tuple(w) for w in info["waist_edges"]} == expected     # the band's top where there is one
    assert len(boundary_loops(pattern)) == loops                   # waist + hem, or waist + two leg hems
    assert sum("labelled 'waist" in x for x in pattern.meta["import_fixes"]) == len(expected)
    pinned = _pinned(box)
    z = box.vertices[:, 2]
    assert pinned.sum() >= 25 and z[pinned].min() > z.max() - 0.05  # all of them at the top, around the body
    assert np.ptp(box.vertices[pinned, 0]) > 0.25 and np.ptp(box.vertices[pinned, 1]) > 0.15


@pytest.mark.parametrize("design", [{"type": "tshirt"}, {"type": "dress", "skirt_style": "aline"},
                                    {"type": "jumpsuit"}], ids=["tshirt", "dress", "jumpsuit"])
def test_tops_dresses_and_jumpsuits_get_no_waist(anny_bodies, tmp_path, design):
    v, f, lm, m = anny_bodies["mean"]
    path = _write(tmp_path, _unlabelled(gc_spec(design, m)), "garment")
    pattern, box, info = imported_box_mesh(path, v, f, lm, CFG)
    assert info["waist_edges"] == [] and not _pinned(box).any()
    assert not any("labelled" in x for x in pattern.meta.get("import_fixes", ()))


def test_a_file_with_waist_labels_is_left_as_it_is(anny_bodies, tmp_path):
    """Our own labels travel in the file: the waist stays where the file puts it, no edge is added."""
    v, f, lm, m = anny_bodies["heavy"]
    path = _write(tmp_path, gc_spec({"type": "skirt", "style": "aline", "waistband": True}, m), "labelled")
    read = read_garmentcode(path)
    pattern, box, info = imported_box_mesh(path, v, f, lm, CFG)
    assert info["waist_edges"] == []
    assert [[e.label for e in p.edges] for p in pattern.panels] == [[e.label for e in p.edges] for p in read.panels]
    assert _pinned(box).any()  # the file's own waistband top
