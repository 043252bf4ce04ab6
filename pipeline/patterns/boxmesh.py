"""Box mesh: every panel triangulated at a target edge length, placed around the body, with the
per-vertex panel id, 2-D rest coordinates and the stitched vertex pairs a cloth simulator needs.

Both edges of a stitch get the same vertex count (the longer edge's) at the same arc-length
fractions (spacing.py), so stitch_pairs pairs vertex k of one edge with vertex k (or n-k for
reversed seams) of the other and a gathered seam's difference is spread evenly along it. Vertices
are not merged across panels: the simulator closes the seams.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import curves
from .frames import complete_landmarks
from .model import Pattern, PatternError
from .placement import PlacementConfig, body_groups, place_panel
from .spacing import BoundarySpacing
from .triangulate import TriangulationConfig, TriangulationError, triangle_angles, triangulate_polygon


@dataclass(frozen=True, kw_only=True)
class BoxMeshConfig:
    """Settings of `build_box_mesh`."""

    edge_length: float = 0.01
    """Target triangle edge length h (m)."""
    max_vertices: int = 0
    """Vertex budget (0 = none): a pattern whose mesh at `edge_length` has more vertices is
    meshed again at a longer edge, so that a garment's simulation cost is bounded whatever the
    body's size (a jumpsuit on a tall heavy body has 2.5x the vertices of one on a short thin
    body at the same edge length)."""
    smoothing_iterations: int = 4
    """Interior smoothing rounds of the triangulation (0 = raw lattice, the naive baseline)."""
    lattice_clearance: float = 0.6
    """Interior lattice points keep this many h from the outline."""
    refine_below: float = 20.5
    """Triangles with a smaller angle (deg) are refined by circumcentre insertion (0 = off)."""
    min_angle: float = 20.0
    """Smallest allowed triangle angle (deg); a worse panel raises PatternError (0 = no check)."""
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    """Wrap settings (clearance from the body etc.)."""
    min_body_distance: float = 0.005
    """Vertices inside the body or closer than this (m) are pushed out to `placement.clearance`."""
    push_iterations: int = 3
    """Rounds of the push-out."""


@dataclass
class BoxMesh:
    """Triangulated, placed panels. Shapes: vertices (N, 3) float metres, faces (F, 3) int
    (counter-clockwise in rest_uv, normals away from the body), panel_id (N,) int into
    panel_names, rest_uv (N, 2) metres (the simulator's rest shape), stitch_pairs (S, 2) int
    vertex pairs to sew, stitch_id (S,) int the pattern stitch each pair belongs to, edge_label
    (N,) int into label_names (-1 inside a panel)."""

    vertices: np.ndarray
    faces: np.ndarray
    panel_id: np.ndarray
    rest_uv: np.ndarray
    stitch_pairs: np.ndarray
    stitch_id: np.ndarray
    edge_label: np.ndarray
    panel_names: list[str]
    label_names: list[str]
    info: dict[str, Any] = field(default_factory=dict)

    def write_npz(self, path) -> Path:
        """Arrays as float32/int32 (DESIGN.md: float32 on disk) plus names and info as JSON."""
        import json
        path = Path(path)
        np.savez_compressed(path, vertices=self.vertices.astype(np.float32), faces=self.faces.astype(np.int32),
                            panel_id=self.panel_id.astype(np.int32), rest_uv=self.rest_uv.astype(np.float32),
                            stitch_pairs=self.stitch_pairs.astype(np.int32), stitch_id=self.stitch_id.astype(np.int32),
                            edge_label=self.edge_label.astype(np.int32),
                            names=np.array(json.dumps({"panels": self.panel_names, "labels": self.label_names,
                                                       "info": self.info})))
        return path

    @staticmethod
    def read_npz(path) -> "BoxMesh":
        import json
        with np.load(path) as z:
            names = json.loads(str(z["names"]))
            return BoxMesh(z["vertices"].astype(float), z["faces"].astype(np.int64), z["panel_id"].astype(np.int64),
                           z["rest_uv"].astype(float), z["stitch_pairs"].astype(np.int64),
                           z["stitch_id"].astype(np.int64), z["edge_label"].astype(np.int64),
                           names["panels"], names["labels"], names["info"])

    def write_ply(self, path) -> Path:
        """Binary PLY (pipeline.meshio): x y z, then per-vertex float properties panel_id and
        uv_0 uv_1 (the rest coordinates); triangle faces. Panels are named in `panel_names`."""
        from core.meshio import write_ply

        path = Path(path)
        write_ply(path, self.vertices, self.faces, {"panel_id": self.panel_id, "uv": self.rest_uv})
        return path


def edge_segment_counts(pattern: Pattern, h: float) -> dict[tuple[str, int], int]:
    """Segments per (panel, edge): ceil(length / h), the same on both sides of each stitch, more
    on edges graded next to a much shorter neighbour (spacing.BoundarySpacing)."""
    sp = BoundarySpacing(pattern, h)
    return {key: sp.count(key) for key in sp.lengths}


def _edge_points(panel, i: int, spacing: BoundarySpacing) -> np.ndarray:
    """The edge's box-mesh vertices (n + 1, 2), start to end."""
    key = (panel.name, i)
    if spacing.uniform(key):  # exactly the even spacing the box mesh always had
        return curves.resample_edge(*panel.edge_endpoints(i), panel.edges[i], spacing.count(key))
    return curves.resample_edge_at(*panel.edge_endpoints(i), panel.edges[i], spacing.fractions(key))


def _panel_mesh(panel, spacing: BoundarySpacing, h, tcfg: TriangulationConfig):
    """(uv (N, 2), tris, boundary index of each edge's points [(n_i + 1,) ...], edge of each
    boundary point) for one panel."""
    pts, edge_pts, owner, start = [], [], [], 0
    for i in range(len(panel.edges)):
        seg = _edge_points(panel, i, spacing)[:-1]
        pts.append(seg)
        owner.append(np.full(len(seg), i))
        edge_pts.append(start + np.arange(len(seg) + 1))
        start += len(seg)
    m = start
    edge_pts = [np.where(ix == m, 0, ix) for ix in edge_pts]  # the last edge ends at point 0
    boundary = np.concatenate(pts)
    if curves.polygon_area(boundary) < 0:
        raise PatternError(f"panel '{panel.name}': outline is clockwise (its front would face the body)",
                           [(panel.name, None, "clockwise outline")])
    uv, tris = triangulate_polygon(boundary, h, tcfg)
    return uv, tris, edge_pts, np.concatenate(owner)


def triangulate_pattern(pattern: Pattern, cfg: BoxMeshConfig = BoxMeshConfig()) -> dict[str, tuple]:
    """Rest meshes of every panel: name -> (uv (N, 2), triangles (T, 3), per edge the indices of
    its n_i + 1 boundary points, per boundary point its edge). Stitched edges get equal counts
    (spacing.BoundarySpacing, graded where a tiny edge meets a long one); an edge Delaunay cannot
    recover is split finer (with its stitch partner) and retried."""
    tcfg = TriangulationConfig(clearance=cfg.lattice_clearance, smoothing_iterations=cfg.smoothing_iterations,
                               min_angle=cfg.refine_below)
    spacing = BoundarySpacing(pattern, cfg.edge_length)
    meshes = {}
    for p in pattern.panels:
        for attempt in range(4):
            try:
                meshes[p.name] = _panel_mesh(p, spacing, cfg.edge_length, tcfg)
                break
            except TriangulationError as e:
                if attempt == 3:
                    raise PatternError(f"panel '{p.name}': could not triangulate its outline ({e})",
                                       [(p.name, None, str(e))]) from e
                owner = np.concatenate([np.full(spacing.count((p.name, i)), i) for i in range(len(p.edges))])
                for i in set(owner[e.segments].tolist()):  # refine the offending edges (and partners)
                    spacing.refine((p.name, i))
        # a refined stitched edge invalidates its partner panel if that was meshed already
        stale = [q for q in meshes
                 if any(spacing.count((q, j)) != meshes[q][2][j].size - 1 for j in range(len(meshes[q][2])))]
        for q in stale:
            meshes[q] = _panel_mesh(pattern.panel(q), spacing, cfg.edge_length, tcfg)
    return meshes


def _within_budget(pattern: Pattern, cfg: BoxMeshConfig) -> tuple[dict[str, tuple], BoxMeshConfig]:
    """(triangulate_pattern's meshes, the config they were made with): at cfg.edge_length, or,
    where that gives more than cfg.max_vertices vertices, at the edge length that fits the budget.
    Vertex count goes as 1 / h^2, so h grows by sqrt(count / budget) (3% more, to land under it);
    a few tries absorb the boundary's share, which goes as 1 / h."""
    meshes = triangulate_pattern(pattern, cfg)
    for _ in range(4):
        count = sum(len(m[0]) for m in meshes.values())
        if not cfg.max_vertices or count <= cfg.max_vertices:
            break
        cfg = replace(cfg, edge_length=round(cfg.edge_length * 1.03 * np.sqrt(count / cfg.max_vertices), 5))
        meshes = triangulate_pattern(pattern, cfg)
    return meshes, cfg


def _check_quality(pattern, meshes, cfg: BoxMeshConfig) -> dict[str, float]:
    worst = {}
    for name, (uv, tris, _, _) in meshes.items():
        worst[name] = float(triangle_angles(uv, tris).min())
        if worst[name] < cfg.min_angle:
            raise PatternError(f"panel '{name}': triangulation reached a minimum angle of {worst[name]:.1f} deg "
                               f"(< {cfg.min_angle}); its outline has a corner too sharp for edge length "
                               f"{cfg.edge_length} m", [(name, None, "sharp corner")])
    return worst


def _push_out(X, body_v, body_f, cfg: BoxMeshConfig) -> int:
    """Move vertices inside the body or nearer than min_body_distance out along the closest
    face's normal to the clearance distance. Returns how many vertices moved."""
    import igl

    fn = np.cross(body_v[body_f[:, 1]] - body_v[body_f[:, 0]], body_v[body_f[:, 2]] - body_v[body_f[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    moved = np.zeros(len(X), bool)
    for _ in range(cfg.push_iterations):
        S, I, C = igl.signed_distance(X, body_v, body_f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)[:3]
        bad = S < cfg.min_body_distance
        if not bad.any():
            break
        X[bad] = C[bad] + cfg.placement.clearance * fn[I[bad]]
        moved |= bad
    return int(moved.sum())


def measured_waist_z(pattern: Pattern, body_v: np.ndarray) -> float | None:
    """z of the waist a bifurcated garment (a panel in a leg frame) was drafted for, when it was
    drafted on this body: its measurements hold a measured waist height and the body's height (Z
    extent) matches theirs to 1 cm. Trousers are drafted from the drop from that waist to the
    crotch, so they are placed there too; other garments keep the joint-estimated waist
    (frames.WAIST_FRACTION: on a short body 4 cm above the narrowest girth, where a skirt's
    waistband, placed snug in that groove instead, rode up only half as far as the body in
    tests/pipeline/sim/test_attachments.py)."""
    m = pattern.measurements
    if not any(p.placement.frame in ("leg_l", "leg_r") for p in pattern.panels):
        return None
    if "waist_height" not in m or "height" not in m or not np.isfinite(float(m["waist_height"])):
        return None
    floor, top = float(body_v[:, 2].min()), float(body_v[:, 2].max())
    if abs((top - floor) - float(m["height"])) > 0.01:
        return None
    return floor + float(m["waist_height"])


def build_box_mesh(pattern: Pattern, body_vertices: np.ndarray, body_faces: np.ndarray,
                   landmarks: Mapping[str, Any], config: BoxMeshConfig = BoxMeshConfig()) -> BoxMesh:
    """Triangulate and place every panel of `pattern` around a body.

    body_vertices (V, 3) metres and body_faces (F, 3): a closed, outward-oriented triangle mesh in
    the body frame (Z up, -Y forward); landmarks: name -> (3,) points (frames.REQUIRED_LANDMARKS)."""
    body_v = np.ascontiguousarray(body_vertices, float)
    body_f = np.ascontiguousarray(body_faces, np.int64)
    lm = complete_landmarks(landmarks, measured_waist_z(pattern, body_v))
    requested = config.edge_length
    meshes, config = _within_budget(pattern, config)
    min_angles = _check_quality(pattern, meshes, config)
    groups = body_groups(body_v, lm)
    labels = sorted({e.label for p in pattern.panels for e in p.edges})
    V, Fs, pid, UV, lab, offset, first = [], [], [], [], [], 0, {}
    for k, p in enumerate(pattern.panels):
        uv, tris, edge_pts, owner = meshes[p.name]
        V.append(place_panel(p, uv, lm, body_v, groups, config.placement))
        Fs.append(tris + offset)
        UV.append(uv)
        pid.append(np.full(len(uv), k))
        el = np.full(len(uv), -1)
        el[:len(owner)] = [labels.index(p.edges[i].label) for i in owner]
        lab.append(el)
        first[p.name] = (offset, edge_pts)
        offset += len(uv)
    pairs, ids = [], []
    for k, st in enumerate(pattern.stitches):
        oa, ea = first[st.a.panel]
        ob, eb = first[st.b.panel]
        a, b = oa + ea[st.a.edge], ob + eb[st.b.edge]
        pair = np.stack([a, b[::-1] if st.reversed else b], axis=1)
        # a dart's two legs share its tip: the tip is its own partner, nothing to sew there
        pair = pair[pair[:, 0] != pair[:, 1]]
        pairs.append(pair)
        ids.append(np.full(len(pair), k))
    X = np.concatenate(V)
    pushed = _push_out(X, body_v, body_f, config)
    info = {"min_angle_deg": min_angles, "pushed_vertices": pushed, "edge_length": config.edge_length,
            "requested_edge_length": requested}
    return BoxMesh(vertices=X, faces=np.concatenate(Fs), panel_id=np.concatenate(pid), rest_uv=np.concatenate(UV),
                   stitch_pairs=np.concatenate(pairs) if pairs else np.zeros((0, 2), np.int64),
                   stitch_id=np.concatenate(ids) if ids else np.zeros(0, np.int64),
                   edge_label=np.concatenate(lab), panel_names=pattern.panel_names, label_names=labels, info=info)
