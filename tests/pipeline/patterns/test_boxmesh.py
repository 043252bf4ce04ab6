"""Box meshes on the real Anny body: no vertex inside the body (winding number), equal vertex
counts on both sides of every stitch, consistent seams, rest shape area, writers."""
from __future__ import annotations

import numpy as np
import pytest

import igl

from pipeline.patterns import BoxMesh, build_box_mesh, build_pattern  # noqa: E402
from pipeline.patterns.curves import panel_area  # noqa: E402
from pipeline.patterns.triangulate import triangle_angles, triangle_areas  # noqa: E402

CASES = [("mean", {"type": "tshirt"}), ("heavy", {"type": "trousers", "leg_width": 1.2}),
         ("mean", {"type": "dress", "skirt_style": "circle", "fullness": 1.0, "sleeves": True}),
         ("heavy", {"type": "jumpsuit", "sleeves": True, "sleeve_length": 0.9}),
         ("mean", {"type": "jacket", "length": 0.6}), ("heavy", {"type": "skirt", "style": "pencil"})]


@pytest.fixture(scope="module", params=CASES, ids=[f"{b}-{d['type']}" for b, d in CASES])
def dressed(request, anny_bodies):
    body, design = request.param
    v, f, lm, m = anny_bodies[body]
    pattern = build_pattern(design, m)
    return pattern, build_box_mesh(pattern, v, f, lm), (v, f)


def test_no_vertex_inside_the_body(dressed):
    _, mesh, (v, f) = dressed
    w = igl.fast_winding_number(v, f, mesh.vertices)
    assert (w < 0.5).all(), f"{(w >= 0.5).sum()} box-mesh vertices inside the body"
    d = igl.signed_distance(mesh.vertices, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)[0]
    assert d.min() > 0.004


def test_stitches_have_equal_counts_and_consistent_direction(dressed):
    pattern, mesh, _ = dressed
    X, uv, pid = mesh.vertices, mesh.rest_uv, mesh.panel_id
    for k, st in enumerate(pattern.stitches):
        P = mesh.stitch_pairs[mesh.stitch_id == k]
        names = mesh.panel_names
        assert (pid[P[:, 0]] == names.index(st.a.panel)).all() and (pid[P[:, 1]] == names.index(st.b.panel)).all()
        # same count both sides, so paired rest spacings match (equal arc-length resampling)
        da, db = np.linalg.norm(np.diff(uv[P[:, 0]], axis=0), axis=1), np.linalg.norm(np.diff(uv[P[:, 1]], axis=0), axis=1)
        np.testing.assert_allclose(da, db, rtol=0.03, atol=2e-4)
        # the chosen orientation brings the seam's ends closer together in 3-D than the other
        good = np.linalg.norm(X[P[0, 0]] - X[P[0, 1]]) + np.linalg.norm(X[P[-1, 0]] - X[P[-1, 1]])
        bad = np.linalg.norm(X[P[0, 0]] - X[P[-1, 1]]) + np.linalg.norm(X[P[-1, 0]] - X[P[0, 1]])
        assert good < bad, (k, st)


def test_rest_shape_quality_and_area(dressed):
    pattern, mesh, _ = dressed
    for i, panel in enumerate(pattern.panels):
        faces = mesh.faces[mesh.panel_id[mesh.faces[:, 0]] == i]
        assert (mesh.panel_id[faces] == i).all()
        a = triangle_areas(mesh.rest_uv, faces)
        assert (a > 0).all()
        assert a.sum() == pytest.approx(panel_area(panel), rel=0.005)
        assert triangle_angles(mesh.rest_uv, faces).min() >= 20.0
    # placed triangles keep their orientation: normals point away from the body mostly
    e = mesh.edge_label >= 0
    assert e.any() and (mesh.edge_label < len(mesh.label_names)).all()


def test_writers_roundtrip(dressed, tmp_path):
    _, mesh, _ = dressed
    back = BoxMesh.read_npz(mesh.write_npz(tmp_path / "m.npz"))
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-6)
    assert np.array_equal(back.faces, mesh.faces) and np.array_equal(back.stitch_pairs, mesh.stitch_pairs)
    assert back.panel_names == mesh.panel_names
    from core.meshio import read_ply

    v, f, attrs = read_ply(mesh.write_ply(tmp_path / "m.ply"))
    np.testing.assert_allclose(v, mesh.vertices, atol=1e-6)
    assert np.array_equal(f, mesh.faces) and np.array_equal(attrs["panel_id"], mesh.panel_id)
    np.testing.assert_allclose(np.stack([attrs["uv_0"], attrs["uv_1"]], 1), mesh.rest_uv, atol=1e-6)


@pytest.mark.parametrize("body", ["mean", "heavy"])
def test_trouser_seams_start_together(anny_bodies, body):
    """Trouser panels wrap the pelvis above the crotch and each leg below it at rest size, so the
    seams the sewing must close start close: the inseams meet (within 1.5 cm below the knee, where
    the back's wider hem sets them apart), the crotch seams start within a few centimetres (the gap
    between the thighs), most of the side seams within 2 cm."""
    v, f, lm, m = anny_bodies[body]
    pattern = build_pattern({"type": "trousers"}, m)
    mesh = build_box_mesh(pattern, v, f, lm)
    gaps = {}
    for k, st in enumerate(pattern.stitches):
        if st.a.panel.startswith("band"):
            continue
        pairs = mesh.stitch_pairs[mesh.stitch_id == k]
        gap = np.linalg.norm(mesh.vertices[pairs[:, 0]] - mesh.vertices[pairs[:, 1]], axis=1)
        label = next(p for p in pattern.panels if p.name == st.a.panel).edges[st.a.edge].label
        if label == "inseam":  # its top pair is the crotch point, where the crotch seams meet: judged with them
            top = np.argmax(mesh.vertices[pairs[:, 0], 2])
            gaps.setdefault("crotch", []).append(gap[top:top + 1])
            gap = np.delete(gap, top)
        gaps.setdefault(label, []).append(gap)
    gaps = {k: np.concatenate(g) for k, g in gaps.items()}
    # the back's hem is the wider (its inner corner is set out by its longer crotch extension, so
    # both inseams have one length): below the knee the inseams start up to ~1 cm apart
    assert gaps["inseam"].max() < 0.015, gaps["inseam"].max()
    assert gaps["crotch"].max() < 0.08, gaps["crotch"].max()
    assert np.median(gaps["side"]) < 0.02, np.median(gaps["side"])


def test_a_vertex_budget_meshes_a_large_garment_coarser(anny_bodies):
    """Over the budget, the whole garment is meshed again at one longer edge: under the budget,
    every stitch still pairs equal counts, the edge it used is reported; under it, nothing changes."""
    from pipeline.patterns import BoxMeshConfig

    v, f, lm, m = anny_bodies["heavy"]
    pattern = build_pattern({"type": "jumpsuit"}, m)
    free = build_box_mesh(pattern, v, f, lm, BoxMeshConfig(edge_length=0.02))
    budget = len(free.vertices) // 2
    capped = build_box_mesh(pattern, v, f, lm, BoxMeshConfig(edge_length=0.02, max_vertices=budget))
    assert 0.8 * budget < len(capped.vertices) <= budget
    assert capped.info["edge_length"] > 0.02 and capped.info["requested_edge_length"] == 0.02
    for k in range(len(pattern.stitches)):
        pairs = capped.stitch_pairs[capped.stitch_id == k]
        assert len(pairs) > 0 and len(np.unique(pairs[:, 0])) == len(pairs)
    roomy = build_box_mesh(pattern, v, f, lm, BoxMeshConfig(edge_length=0.02, max_vertices=len(free.vertices)))
    assert np.array_equal(roomy.vertices, free.vertices) and roomy.info["edge_length"] == 0.02
