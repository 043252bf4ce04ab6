"""The shared core's files (atomic writes, checksums) and mesh operations on hand-made inputs."""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from core import files, mesh


def test_an_interrupted_atomic_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    files.write_json_atomic(path, {"x": 1})
    with pytest.raises(RuntimeError):
        with files.atomic_writer(path) as fh:
            fh.write(b'{"x": 2')
            raise RuntimeError("killed mid-write")
    assert json.loads(path.read_text()) == {"x": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_checksums_and_nan_policy(tmp_path):
    digest = files.write_bytes_atomic(tmp_path / "sub" / "b.bin", b"abc" * 1000)
    assert digest == hashlib.sha256(b"abc" * 1000).hexdigest() == files.file_sha256(tmp_path / "sub" / "b.bin", chunk=7)
    with pytest.raises(ValueError):
        files.write_json_atomic(tmp_path / "c.json", {"loss": float("nan")})
    files.write_json_atomic(tmp_path / "c.json", {"loss": float("nan")}, allow_nan=True)
    assert "NaN" in (tmp_path / "c.json").read_text()


def _two_triangles():
    """A unit square split along its diagonal, its two triangles as separate panels (6 vertices)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    return v, np.array([[0, 1, 2], [3, 4, 5]])


def test_weld_merges_stitched_pairs_at_their_mean():
    v, f = _two_triangles()
    v[3] += [0.02, 0, 0]  # the stitched copies sit a little apart
    merged, faces, wmap, keep = mesh.weld(v, f, np.array([[0, 3], [2, 4]]))
    assert len(merged) == 4 and keep.all() and (wmap[[0, 3]] == wmap[0]).all()
    assert np.allclose(merged[wmap[0]], [0.01, 0, 0])
    assert len(mesh.edges(faces)) == 5  # the square with its diagonal
    _, counts = mesh.unique_edges(faces)
    assert sorted(counts) == [1, 1, 1, 1, 2]  # open boundary, one shared diagonal
    assert not mesh.is_watertight(faces) and mesh.is_consistently_oriented(faces)


def test_normals_and_area_uniform_samples():
    v, f = _two_triangles()
    n, area = mesh.face_normals(v, f)
    assert np.allclose(n, [0, 0, 1]) and np.allclose(area, 0.5)
    assert np.allclose(mesh.vertex_normals(v, f), [0, 0, 1])
    face, bary = mesh.sample_surface(v, f, 20000, np.random.default_rng(0), face_weights=np.array([1.0, 3.0]))
    assert abs(np.mean(face == 1) - 0.75) < 0.02  # area x weight
    p = mesh.surface_points(v, f, face, bary)
    assert (bary >= 0).all() and np.allclose(bary.sum(1), 1)
    assert abs(np.mean(p[face == 0, 0] > 2 / 3) - 5 / 9) < 0.03  # uniform on the triangle, no sqrt bias


def test_unique_pairs_is_numpys_row_wise_unique():
    rng = np.random.default_rng(3)
    for n, m in ((1, 5), (7, 40), (3000, 20000)):
        p = rng.integers(0, n, (m, 2))
        got, want = mesh.unique_pairs(p), np.unique(p, axis=0, return_counts=True)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    for odd in (np.zeros((0, 2), np.int64), np.array([[-1, 2], [0, 0], [-1, 2]])):  # empty; padding entries
        got, want = mesh.unique_pairs(odd), np.unique(odd, axis=0, return_counts=True)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    # a tetrahedron: six edges, each shared by two faces
    e, c = mesh.unique_edges(np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [0, 2, 3]]))
    assert e.tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]] and (c == 2).all()
