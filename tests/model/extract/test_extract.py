"""Mesh extraction: marching cubes on analytic fields (watertight, oriented, accurate), the
derived case table, and MeshUDF on an open surface (boundary loops kept)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.mesh import boundary_loops, is_consistently_oriented, is_watertight, unique_edges
from model.extract.grid import GridConfig
from model.extract.marching import marching_cubes
from model.extract.meshops import hole_report
from model.extract.sdf import extract_sdf
from model.extract.tables import triangle_table
from model.extract.udf import extract_udf

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def _sphere_grid(n: int, r: float):
    g = torch.linspace(-1, 1, n)
    x, y, z = torch.meshgrid(g, g, g, indexing="ij")
    return (x ** 2 + y ** 2 + z ** 2).sqrt() - r, 2.0 / (n - 1)


@pytest.mark.parametrize("device", DEVICES)
def test_sphere_is_watertight_oriented_and_accurate(device):
    values, h = _sphere_grid(48, 0.63)
    v, f = marching_cubes(values.to(device), (-1, -1, -1), h)
    v, f = v.cpu().numpy().astype(np.float64), f.cpu().numpy()
    assert is_watertight(f) and is_consistently_oriented(f)
    edges, _ = unique_edges(f)
    assert len(v) - len(edges) + len(f) == 2  # one sphere: Euler characteristic 2
    assert np.abs(np.linalg.norm(v, axis=1) - 0.63).max() < h  # radius error below a voxel
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert volume == pytest.approx(4 / 3 * np.pi * 0.63 ** 3, rel=0.01)  # > 0: normals outward


def test_table_gives_manifold_edges_on_noise():
    """Every interior edge of the mesh of a random field has exactly two triangles (no
    non-manifold edges from ambiguous faces); the table's trivial cases are right."""
    torch.manual_seed(0)
    v, f = marching_cubes(torch.randn(14, 14, 14), (0, 0, 0), 1.0)
    _, counts = unique_edges(f.numpy())
    assert set(np.unique(counts)) <= {1, 2}
    table, n = triangle_table()
    assert n[0] == n[255] == 0 and n[1] == 1 and table.shape == (256, 5, 3)
    assert table[1, 0].tolist() == [0, 4, 8]  # corner 0 cut off by its x, y and z edges


def _cylinder_udf(p: torch.Tensor) -> torch.Tensor:
    """Distance to an open cylinder (radius 0.3, |z| <= 0.3): a surface with two boundary loops."""
    r = (p[:, 0] ** 2 + p[:, 1] ** 2).sqrt()
    dz = (p[:, 2].abs() - 0.3).clamp_min(0)
    return ((r - 0.3) ** 2 + dz ** 2 + 1e-12).sqrt()


@pytest.mark.parametrize("device", DEVICES)
def test_udf_extraction_keeps_an_open_surface_open(device):
    grid = GridConfig(resolution=48, lo=(-0.5, -0.5, -0.5), hi=(0.5, 0.5, 0.5), chunk=20000)
    v, f = extract_udf(_cylinder_udf, grid, device=device)
    h = grid.spacing
    assert boundary_loops(f) == 2  # hem and top edge
    r = np.hypot(v[:, 0], v[:, 1])
    assert np.abs(r - 0.3).max() < h
    assert abs(v[:, 2].max() - 0.3) < h and abs(v[:, 2].min() + 0.3) < h
    _, counts = unique_edges(f)
    assert (counts == 2).mean() > 0.95  # a surface, not a soup


def test_sdf_extraction_from_a_callable_and_grid_shape():
    grid = GridConfig(resolution=40, lo=(-0.5, -0.3, -0.5), hi=(0.5, 0.3, 0.5))
    assert grid.shape[1] < grid.shape[0] == grid.shape[2] == 40
    v, f = extract_sdf(lambda p: p.norm(dim=-1) - 0.25, grid)
    assert is_watertight(f) and np.abs(np.linalg.norm(v, axis=1) - 0.25).max() < grid.spacing


def test_empty_fields_give_empty_meshes():
    grid = GridConfig(resolution=8, lo=(0, 0, 0), hi=(1, 1, 1))
    v, f = extract_sdf(lambda p: torch.ones(len(p)), grid)
    assert len(v) == 0 and len(f) == 0
    v, f = extract_udf(lambda p: torch.ones(len(p)) + 0 * p.sum(-1), grid)
    assert len(f) == 0


def _counting(field):
    """The field, and a list that receives the number of points of every call."""
    calls = []

    def counted(p):
        calls.append(len(p))
        return field(p)
    return counted, calls


@pytest.mark.parametrize("kind", ["sdf", "udf"])
def test_narrow_band_extraction_is_the_dense_mesh_for_a_fraction_of_the_points(kind):
    """Coarse-to-fine evaluation gives the very mesh of the dense one (the band holds every
    surface cube, and inside it the values are the dense ones), from a fraction of the field's
    evaluations; on a box that does not divide by the coarse factor too."""
    from dataclasses import replace

    from model.extract.band import evaluate_banded
    from model.extract.grid import evaluate
    from model.extract.sdf import SDFExtractConfig
    from model.extract.udf import UDFExtractConfig

    grid = GridConfig(resolution=97, lo=(-0.5, -0.45, -0.5), hi=(0.5, 0.45, 0.5), chunk=50000)  # 97 x 88 x 97
    sphere = lambda p: p.norm(dim=-1) - 0.3  # noqa: E731
    field = sphere if kind == "sdf" else _cylinder_udf
    extract, cfg = (extract_sdf, SDFExtractConfig()) if kind == "sdf" else (extract_udf, UDFExtractConfig())
    counted, calls = _counting(field)
    v_band, f_band = extract(counted, grid, cfg)
    banded_points = sum(calls)
    v_dense, f_dense = extract(field, grid, replace(cfg, band_coarse=1))
    np.testing.assert_array_equal(f_band, f_dense)
    np.testing.assert_allclose(v_band, v_dense, atol=1e-6)
    dense_points = int(np.prod(grid.shape))
    assert banded_points < 0.5 * dense_points, (banded_points, dense_points)  # UDF: + band gradients, centroids
    # far from the surface the upsampled coarse field keeps the sign and the size of the distance
    values, stats = evaluate_banded(field, grid)
    exact = evaluate(field, grid)
    assert stats["dense"] == dense_points and stats["fine"] + stats["coarse"] < 0.35 * dense_points
    assert bool(((values > 0) == (exact > 0)).all())
    assert float((values - exact).abs().max()) < 4 * grid.spacing


def _noisy_cylinder_udf(p: torch.Tensor) -> torch.Tensor:
    """The open cylinder's distance with a learned UDF's faults near the sheet: a 2 mm floor and
    3 mm ripples (period ~3 voxels)."""
    ripple = 0.003 * torch.sin(97.0 * p[:, 0]) * torch.sin(89.0 * p[:, 1]) * torch.sin(83.0 * p[:, 2])
    return (_cylinder_udf(p) + 0.002 + ripple).clamp_min(0.0)


def _radial(points: np.ndarray) -> np.ndarray:
    out = points.copy()
    out[:, 2] = 0.0
    return out


def test_the_offset_shell_keeps_a_noisy_sheet_whole_and_its_openings_open():
    """Through the closed offset shell and an outward field, a UDF with a floor and ripples near
    its sheet comes out with exactly its two openings, on the cylinder, as a manifold sheet."""
    grid = GridConfig(resolution=48, lo=(-0.5, -0.5, -0.5), hi=(0.5, 0.5, 0.5), chunk=20000)
    h = grid.spacing
    v, f = extract_udf(_noisy_cylinder_udf, grid, outward=_radial)
    report = hole_report(v, f, openings=2)
    assert report["boundary_loops"] == 2 and report["whole"], report
    r = np.hypot(v[:, 0], v[:, 1])
    assert np.median(np.abs(r - 0.3)) < 0.05 * h and np.abs(r - 0.3).max() < h  # the worst: at the rims
    assert abs(v[:, 2].max() - 0.3) < h and abs(v[:, 2].min() + 0.3) < h
    _, counts = unique_edges(f)
    assert (counts <= 2).all()


def test_hole_report_finds_a_punched_hole_and_its_size():
    """A flat 5 x 5 cm sheet of 1 cm squares with one square removed: its outline is the one
    opening, the square a hole of 1 cm^2 and 4 cm perimeter."""
    n = 6
    ij = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    v = np.c_[ij * 0.01, np.zeros(len(ij))]  # 1 cm squares
    quads = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1) for i in range(n - 1) for j in range(n - 1)]
    faces = [(a, b, c) for k, (a, b, c, d) in enumerate(quads) if k != 12] + \
            [(a, c, d) for k, (a, b, c, d) in enumerate(quads) if k != 12]
    report = hole_report(v, np.array(faces), openings=1)
    assert report["boundary_loops"] == 2 and report["holes"] == 1
    assert abs(report["largest_hole_cm2"] - 1.0) < 1e-6 and abs(report["largest_hole_perimeter_cm"] - 4.0) < 1e-6
    assert report["whole"]  # 1 cm^2 is the bar's limit, one extra loop allowed
    assert not hole_report(v, np.array(faces), openings=0)["whole"]  # then the outline is a 25 cm^2 hole


def test_smoothed_layer_scores_overrule_a_sideways_outward_field():
    """Where the outward field turns across the sheet (a skirt drawn in between the legs), the raw
    per-face choice of the outer layer flips face by face and punches holes; averaged over
    neighbours (UDFExtractConfig.shell_smoothing_m) each layer keeps its side."""
    from model.extract.udf import UDFExtractConfig

    def sideways(points: np.ndarray) -> np.ndarray:  # radial, but tangential in a band round the front
        out = _radial(points)
        band = (points[:, 1] < -0.2) & (np.abs(points[:, 2]) < 0.1)
        out[band] = np.c_[np.sign(points[band, 0]) + 0.3 * np.sin(200 * points[band, 2]), 0.0 * points[band, 1],
                          np.zeros(band.sum())]
        return out

    grid = GridConfig(resolution=48, lo=(-0.5, -0.5, -0.5), hi=(0.5, 0.5, 0.5), chunk=20000)
    raw = hole_report(*extract_udf(_noisy_cylinder_udf, grid, UDFExtractConfig(shell_smoothing_m=0.0), outward=sideways), 2)
    smoothed = hole_report(*extract_udf(_noisy_cylinder_udf, grid, outward=sideways), 2)
    assert raw["holes"] > 0, raw
    assert smoothed["boundary_loops"] == 2 and smoothed["whole"], smoothed
