"""Our triangulation: area within 0.5% of the outline, no degenerate triangles (min angle >= 20
deg), boundary points kept, on every panel of every garment type and on hard shapes."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.patterns import GARMENT_TYPES, TriangulationConfig, build_pattern, triangulate_polygon
from pipeline.patterns.boxmesh import edge_segment_counts
from pipeline.patterns.curves import panel_area, polygon_area, resample_edge
from pipeline.patterns.triangulate import points_in_polygon, triangle_angles, triangle_areas

from .conftest import LARGE

H = 0.01


def _boundary(panel, counts):
    return np.concatenate([resample_edge(*panel.edge_endpoints(i), e, counts[(panel.name, i)])[:-1]
                           for i, e in enumerate(panel.edges)])


def _check(boundary, pts, tris, true_area):
    assert np.array_equal(pts[:len(boundary)], boundary)  # boundary vertices never move
    areas = triangle_areas(pts, tris)
    assert (areas > 0).all()  # counter-clockwise, none flat
    assert abs(areas.sum() - true_area) <= 0.005 * true_area
    assert triangle_angles(pts, tris).min() >= 20.0
    used = np.zeros(len(pts), bool)
    used[tris.ravel()] = True
    assert used.all()  # every point is in the mesh
    assert points_in_polygon(pts[tris].mean(1), boundary).all()


@pytest.mark.parametrize("garment", GARMENT_TYPES)
def test_every_panel_of_every_garment(garment):
    p = build_pattern({"type": garment}, LARGE)
    counts = edge_segment_counts(p, H)
    for panel in p.panels:
        b = _boundary(panel, counts)
        pts, tris = triangulate_polygon(b, H)
        _check(b, pts, tris, panel_area(panel))  # area of the true curved outline


@pytest.mark.parametrize("smoothing", [0, 3])
def test_hard_shapes(smoothing):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    star = np.stack([np.cos(t), np.sin(t)], 1) * (0.25 + 0.08 * np.cos(5 * t))[:, None]
    comb = np.array([[0, 0], [0.5, 0], [0.5, 0.3], [0.4, 0.3], [0.4, 0.06], [0.3, 0.06], [0.3, 0.3], [0.2, 0.3],
                     [0.2, 0.06], [0.1, 0.06], [0.1, 0.3], [0, 0.3]])
    for poly in (star, comb):
        seg = [resample_edge(poly[i], poly[(i + 1) % len(poly)], _LINE,
                             int(np.ceil(np.linalg.norm(poly[(i + 1) % len(poly)] - poly[i]) / H)))[:-1]
               for i in range(len(poly))]
        b = np.concatenate(seg)
        pts, tris = triangulate_polygon(b, H, TriangulationConfig(smoothing_iterations=smoothing))
        _check(b, pts, tris, polygon_area(b))


from pipeline.patterns.model import Edge  # noqa: E402

_LINE = Edge()


def test_narrow_slit_is_refined_until_delaunay_respects_it():
    """A 3 mm slit whose sides are sampled out of step: at 1 cm spacing Delaunay joins its two
    sides, so the slit edges (and their stitch partners) are split finer and the panel retried."""
    from pipeline.patterns import BoxMeshConfig, EdgeRef, Panel, Pattern, Stitch, triangulate_pattern, validate_pattern

    g = 0.0015
    verts = ((0, 0), (0.3, 0), (0.3, 0.3), (0.15 + g, 0.3), (0.15 + g, 0.1), (0.15 - g, 0.113), (0.15 - g, 0.3),
             (0, 0.3))
    u = Panel("u", vertices=verts, edges=tuple(Edge(label=f"e{i}") for i in range(8)))
    strip = Panel("strip", vertices=((0, 0), (0.2, 0), (0.2, 0.05), (0, 0.05)), edges=(Edge(),) * 4)
    p = Pattern("slit", panels=(u, strip), stitches=(Stitch(EdgeRef("u", 3), EdgeRef("strip", 0)),))
    validate_pattern(p)
    meshes = triangulate_pattern(p, BoxMeshConfig())
    uv, tris, edge_pts, _ = meshes["u"]
    assert len(edge_pts[3]) - 1 > 20  # refined from 20 segments
    assert len(meshes["strip"][2][0]) == len(edge_pts[3])  # the partner followed
    b = np.concatenate([uv[ix[:-1]] for ix in edge_pts])
    _check(b, uv, tris, panel_area(u))
