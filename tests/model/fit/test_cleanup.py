"""Scan clean-up before fitting (`model.fit.cleanup`, pymeshlab), on the real mean Anny body made
into the kinds of mess real scans have."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.meshio import write_ply
from model.fit.cleanup import CleanupConfig, clean_scan
from model.fit.inputs import load_scan


@pytest.fixture(scope="module")
def body(body_model):
    """The mean body's skin (V, 3) metres and its triangles (F, 3)."""
    v = body_model.mean_body().rest_vertices[0].detach().cpu().numpy().astype(np.float64)
    used, f = np.unique(np.asarray(body_model.shell_faces, np.int64), return_inverse=True)
    return v[used], f.reshape(-1, 3)


def messy(v, f, rng):
    """The body as a triangle soup (every face its own corners, as STL stores it), plus a floating
    blob of 60 faces 40 cm in front of it, plus a fin: two extra faces on one edge of the body."""
    soup_v, soup_f = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    blob_v = rng.normal(scale=0.01, size=(40, 3)) + v.mean(0) + [0.0, -0.4, 0.0]
    blob_f = np.array([[i, (i + 1) % 40, (i + 7) % 40] for i in range(40)] +
                      [[i, (i + 3) % 40, (i + 11) % 40] for i in range(20)]) + len(soup_v)
    a, b = soup_f[0, 0], soup_f[0, 1]
    fin_v = np.array([v[f[0, 0]] + [0.0, 0.0, 0.02], v[f[0, 0]] + [0.02, 0.0, 0.0]])
    k = len(soup_v) + len(blob_v)
    fin_f = np.array([[a, b, k], [b, a, k + 1]])
    return np.concatenate([soup_v, blob_v, fin_v]), np.concatenate([soup_f, blob_f, fin_f])


def test_duplicates_fins_and_floating_shells_are_cleaned_and_counted(body):
    v, f = body
    mv, mf = messy(v, f, np.random.default_rng(0))
    out_v, out_f, normals, rep = clean_scan(mv, mf, np.zeros_like(mv))
    assert rep["duplicate_vertices_merged"] == len(mv) - len(v) - 42  # the soup's repeats: back to the body's
    assert rep["non_manifold_faces_removed"] >= 1  # the fin's edge is shared by 4 faces
    assert rep["small_shells"]["removed"] and rep["small_shells"]["faces"] >= 55, rep["small_shells"]
    assert normals is None and rep["changed"]  # the file's normals no longer match: recomputed later
    # what is left is the body, within one face of it, and nothing 40 cm in front of it
    assert abs(len(out_f) - len(f)) <= 2 and abs(len(out_v) - len(v)) <= 2, (len(out_f), len(f))
    assert out_v[:, 1].min() > v[:, 1].min() - 0.01
    # pymeshlab ran in a child process: loaded here, its libraries break a later `import bpy`
    import sys
    assert "pymeshlab" not in sys.modules


def test_a_clean_mesh_is_left_alone_and_large_ones_are_decimated(body):
    v, f = body
    n = np.ones_like(v)
    out_v, out_f, normals, rep = clean_scan(v, f, n)
    assert (len(out_v), len(out_f), rep["changed"]) == (len(v), len(f), False) and normals is n
    assert rep["decimated"] is None
    out_v, out_f, _, rep = clean_scan(v, f, None, CleanupConfig(max_faces=len(f) // 4))
    assert rep["decimated"] == {"from_faces": len(f), "to_faces": len(out_f)} and len(out_f) <= len(f) // 4 + 2
    # the decimated surface stays on the body (quadric collapse keeps the shape, not the faces)
    from scipy.spatial import cKDTree
    assert np.quantile(cKDTree(v).query(out_v)[0], 0.99) < 0.02


def test_a_scan_in_many_pieces_keeps_its_pieces(body):
    """Small shells that are a large part of the scan (a scan in tiles) are not noise: kept, and
    the report says why."""
    v, f = body
    pieces = np.concatenate([v + [0.3 * i, 0.0, 0.0] for i in range(3)]) * 0.05  # three tiny bodies
    faces = np.concatenate([f + i * len(v) for i in range(3)])
    big = np.concatenate([pieces, v * 2.0 + [1.0, 0, 0]])
    all_f = np.concatenate([faces, f + len(pieces)])
    _, out_f, _, rep = clean_scan(big, all_f, None)
    assert not rep["small_shells"]["removed"] and "kept_because" in rep["small_shells"]
    assert len(out_f) == len(all_f)


def test_load_scan_reports_the_cleanup_and_can_skip_it(tmp_path, body):
    v, f = body
    mv, mf = messy(v * 100.0, f, np.random.default_rng(1))  # centimetres
    write_ply(tmp_path / "messy.ply", mv, mf)
    data = load_scan(tmp_path / "messy.ply")
    rep = data.report["cleanup"]
    assert rep["duplicate_vertices_merged"] > 0 and rep["small_shells"]["removed"], rep
    assert data.report["components"]["count"] == 1, data.report["components"]
    json.dumps(data.report)  # fit.json takes it as it is
    raw = load_scan(tmp_path / "messy.ply", cleanup=CleanupConfig(enabled=False))
    assert raw.report["cleanup"] == {"enabled": False} and raw.report["components"]["count"] > 1
