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


@pytest.mark.parametrize("fmt", ["ply", "obj", "stl", "off", "glb"])
def test_write_mesh_in_every_format_reads_back_through_the_scan_reader(tmp_path, fmt):
    """`write_mesh` (ours for PLY, trimesh for the rest) gives files the fit's scan reader (ours
    and trimesh's) reads back to the same surface; the same arrays give the same bytes."""
    from core.meshio import MESH_FORMATS, write_mesh
    from model.fit.inputs import read_scan_file
    from pipeline.model_cli import _MESH_FORMATS

    assert _MESH_FORMATS == MESH_FORMATS  # the CLI's literal (its start-up imports no numpy)
    rng = np.random.default_rng(0)
    v = rng.random((30, 3))
    f = np.array([[i, (i + 1) % 30, (i + 2) % 30] for i in range(0, 30, 3)])
    a, b = write_mesh(tmp_path / f"a.{fmt}", v, f), write_mesh(tmp_path / f"b.{fmt}", v, f)
    assert a.read_bytes() == b.read_bytes()
    rv, rf, _, _ = read_scan_file(a)
    tri = np.sort(rv[rf].reshape(-1, 3), axis=0)
    assert len(rf) == len(f) and np.allclose(tri, np.sort(v[f].reshape(-1, 3), axis=0), atol=1e-6)


def test_write_mesh_refuses_an_unknown_format_and_bad_arrays(tmp_path):
    from core.meshio import write_mesh

    with pytest.raises(ValueError, match=r"x\.dae: unknown mesh format 'dae'; write one of ply, obj"):
        write_mesh(tmp_path / "x.dae", np.zeros((3, 3)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match=r"x\.obj: need finite vertices"):
        write_mesh(tmp_path / "x.obj", np.full((3, 3), np.nan), np.array([[0, 1, 2]]))
    assert not any(tmp_path.iterdir())
