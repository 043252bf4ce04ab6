"""PLY files: round trip, determinism, files from other tools (ASCII, quads), clear errors."""
from __future__ import annotations

import numpy as np
import pytest

from core.meshio import MeshFileError, read_ply, write_ply


def test_round_trip_with_attributes_is_deterministic(tmp_path):
    rng = np.random.default_rng(0)
    v, f = rng.random((20, 3)), rng.integers(0, 20, (30, 3))
    attrs = {"weights": rng.random((20, 4)), "panel": np.arange(20)}
    write_ply(tmp_path / "a.ply", v, f, attrs)
    write_ply(tmp_path / "b.ply", v, f, attrs)
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()
    rv, rf, ra = read_ply(tmp_path / "a.ply")
    assert np.allclose(rv, v, atol=1e-7) and np.array_equal(rf, f)
    assert np.allclose(ra["weights_3"], attrs["weights"][:, 3], atol=1e-7) and np.array_equal(ra["panel"], np.arange(20))


def test_ascii_quads_from_another_tool(tmp_path):
    (tmp_path / "q.ply").write_text(
        "ply\nformat ascii 1.0\ncomment made elsewhere\nelement vertex 4\nproperty double x\nproperty double y\n"
        "property double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    v, f, _ = read_ply(tmp_path / "q.ply")
    assert v.shape == (4, 3) and f.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_bad_files_name_the_file(tmp_path):
    (tmp_path / "x.ply").write_text("solid stl\n")
    with pytest.raises(MeshFileError, match=r"x\.ply: not a PLY file"):
        read_ply(tmp_path / "x.ply")
    with pytest.raises(MeshFileError, match=r"nope\.ply: cannot open"):
        read_ply(tmp_path / "nope.ply")
    with pytest.raises(ValueError, match="NaN"):
        write_ply(tmp_path / "n.ply", np.full((3, 3), np.nan), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="out of range"):
        write_ply(tmp_path / "n.ply", np.zeros((3, 3)), np.array([[0, 1, 3]]))
