"""Pattern validation: every problem is reported with the panel and edge it concerns.

`validate_pattern` collects all issues and raises one PatternError listing them (its `issues`
attribute keeps them structured as (panel, edge, message)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import curves
from .frames import FRAMES, LANDMARK_NAMES
from .model import Pattern, PatternError, Panel


@dataclass(frozen=True, kw_only=True)
class ValidationConfig:
    """Tolerances of `validate_pattern`."""

    length_tol: float = 0.01
    """Largest relative length difference of two stitched edges (0.01 = 1%) of drafted patterns
    (our programs: their seams are solved to be equal)."""
    imported: bool = False
    """The pattern comes from a file (GarmentCode etc.): seams use `imported_length_tol`."""
    imported_length_tol: float = 0.6
    """Largest relative length difference of stitched edges of imported patterns. GarmentCode
    eases seams and gathers them on purpose (a skirt onto its waistband by ~55%, trousers by ~35%
    in its 2021 templates); the box mesh gives both edges the same vertex count at the same
    arc-length fractions, so the difference is spread evenly along the seam and the simulator
    gathers it."""
    min_edge_length: float = 1e-3
    """Edges shorter than this (metres) count as zero-length."""
    curve_samples: int = 32
    """Polyline samples per curved edge for the self-intersection test."""


def _edge_name(panel: Panel, i: int) -> str:
    label = panel.edges[i].label if 0 <= i < len(panel.edges) else ""
    return f"edge {i}" + (f" ({label})" if label else "")


def _segments(panel: Panel, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Outline as segments: starts/ends (k, 2, 2) and the edge index of each segment (k,)."""
    pts, ids = [], []
    for i, e in enumerate(panel.edges):
        seg = curves.dense_edge(*panel.edge_endpoints(i), e, n)
        pts.append(np.stack([seg[:-1], seg[1:]], axis=1))
        ids.append(np.full(len(seg) - 1, i))
    return np.concatenate(pts), np.concatenate(ids)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[...,0]


def _point_seg_dist(p, a, b):
    ab = b - a
    t = np.clip(np.einsum("...i,...i", p - a, ab) / np.maximum(np.einsum("...i,...i", ab, ab), 1e-30), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def self_intersections(panel: Panel, n: int = 32, tol: float = 1e-7) -> list[tuple[int, int]]:
    """Pairs of edge indices (i <= j) whose polylines cross or touch away from shared corners."""
    seg, eid = _segments(panel, n)
    k = len(seg)
    i, j = np.triu_indices(k, 1)
    adjacent = (j - i == 1) | ((i == 0) & (j == k - 1))
    i, j = i[~adjacent], j[~adjacent]
    a0, a1, b0, b1 = seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1]
    d1, d2 = _cross(a1 - a0, b0 - a0), _cross(a1 - a0, b1 - a0)
    d3, d4 = _cross(b1 - b0, a0 - b0), _cross(b1 - b0, a1 - b0)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    touching = np.minimum.reduce([_point_seg_dist(a0, b0, b1), _point_seg_dist(a1, b0, b1),
                                  _point_seg_dist(b0, a0, a1), _point_seg_dist(b1, a0, a1)]) < tol
    hit = crossing | touching
    return sorted({(int(min(x, y)), int(max(x, y))) for x, y in zip(eid[i[hit]], eid[j[hit]])})


def _panel_issues(panel: Panel, cfg: ValidationConfig) -> list[tuple[str | None, int | None, str]]:
    out = []
    name = panel.name
    if len(panel.edges) < 2:
        return [(name, None, f"panel '{name}': an outline needs at least 2 edges, got {len(panel.edges)}")]
    lengths = curves.panel_edge_lengths(panel)
    short = [i for i, L in enumerate(lengths) if L < cfg.min_edge_length]
    for i in short:
        out.append((name, i, f"panel '{name}' {_edge_name(panel, i)}: zero-length edge "
                             f"({lengths[i]:.2e} m < {cfg.min_edge_length} m; remove vertex {i} or "
                             f"{(i + 1) % len(panel.edges)}, or sew the edge to an equally short one)"))
    if not short:
        for a, b in self_intersections(panel, cfg.curve_samples):
            where = f"{_edge_name(panel, a)} crosses itself" if a == b else \
                f"{_edge_name(panel, a)} intersects {_edge_name(panel, b)}"
            out.append((name, a, f"panel '{name}': self-intersecting outline: {where}"))
        if not out and abs(curves.panel_area(panel)) < cfg.min_edge_length ** 2:
            out.append((name, None, f"panel '{name}': outline encloses no area"))
    pl = panel.placement
    if pl.frame not in FRAMES:
        out.append((name, None, f"panel '{name}': unknown placement frame {pl.frame!r} (one of {sorted(FRAMES)})"))
    if pl.anchor is not None and pl.anchor not in LANDMARK_NAMES:
        out.append((name, None, f"panel '{name}': unknown anchor landmark {pl.anchor!r}"))
    return out


def _stitch_issues(pattern: Pattern, cfg: ValidationConfig) -> list[tuple[str | None, int | None, str]]:
    out, used = [], {}
    panels = {p.name: p for p in pattern.panels}
    lengths = {p.name: curves.panel_edge_lengths(p) for p in pattern.panels}
    for s, st in enumerate(pattern.stitches):
        ok = True
        for side in (st.a, st.b):
            p = panels.get(side.panel)
            if p is None:
                out.append((side.panel, side.edge, f"stitch {s}: missing panel '{side.panel}'"))
                ok = False
            elif not (0 <= side.edge < len(p.edges)):
                out.append((side.panel, side.edge, f"stitch {s}: panel '{side.panel}' has no edge {side.edge} "
                                                   f"(it has {len(p.edges)})"))
                ok = False
            else:
                key = (side.panel, side.edge)
                if key in used:
                    out.append((side.panel, side.edge, f"stitch {s}: panel '{side.panel}' "
                                f"{_edge_name(p, side.edge)} is already sewn by stitch {used[key]}"))
                used[key] = s
        if not ok:
            continue
        if (st.a.panel, st.a.edge) == (st.b.panel, st.b.edge):
            out.append((st.a.panel, st.a.edge, f"stitch {s}: an edge cannot be sewn to itself"))
            continue
        la, lb = lengths[st.a.panel][st.a.edge], lengths[st.b.panel][st.b.edge]
        rel = abs(la - lb) / max(la, lb, 1e-12)
        tol = cfg.imported_length_tol if cfg.imported else cfg.length_tol
        if rel > tol:
            pa, pb = panels[st.a.panel], panels[st.b.panel]
            out.append((st.a.panel, st.a.edge,
                        f"stitch {s}: panel '{pa.name}' {_edge_name(pa, st.a.edge)} is {la:.4f} m but panel "
                        f"'{pb.name}' {_edge_name(pb, st.b.edge)} is {lb:.4f} m ({100 * rel:.1f}% apart, "
                        f"more than {100 * tol:g}%): make the edges match or sew other edges"))
    return out


def pattern_issues(pattern: Pattern, config: ValidationConfig = ValidationConfig()):
    """All problems of `pattern` as (panel, edge, message) triples; empty when valid."""
    out = []
    names = [p.name for p in pattern.panels]
    for dup in sorted({n for n in names if names.count(n) > 1}):
        out.append((dup, None, f"panel name '{dup}' is used more than once"))
    if not pattern.panels:
        out.append((None, None, "the pattern has no panels"))
    for p in pattern.panels:
        out.extend(_panel_issues(p, config))
    out.extend(_stitch_issues(pattern, config))
    return out


def validate_pattern(pattern: Pattern, config: ValidationConfig = ValidationConfig(), source: str | None = None) -> None:
    """Raise PatternError naming every invalid panel/edge/stitch; return None when valid.
    `source` (the file an imported pattern came from) leads the message."""
    issues = pattern_issues(pattern, config)
    if issues:
        what = f"file '{source}'" if source else f"pattern '{pattern.name}'"
        head = f"{what} is invalid ({len(issues)} problem{'s' * (len(issues) > 1)}): "
        raise PatternError(head + "; ".join(m for _, _, m in issues), issues)
