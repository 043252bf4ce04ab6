"""Reading GarmentCode pattern specifications (current format and 2021 dataset templates) into
our Pattern; see garmentcode.py for the format notes. Every malformed part raises PatternError
naming the file, the panel, edge or stitch, and what to change.

After reading, panels placed by GarmentCode's own data (frame "body") are brought to our
conventions (gc_fix.py): counter-clockwise outlines facing away from the body, no sub-millimetre
edges. What changed is listed in `Pattern.meta["import_fixes"]` (absent when nothing did). The
panels stay in the file's body frame; gc_frame.map_onto_body moves them onto a body."""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from core.rotations import euler_to_matrix, matrix_to_euler, matrix_to_rotvec

from . import curves
from .gc_fix import merge_tiny_edges, normalise_facing
from .model import Edge, EdgeRef, Panel, Pattern, PatternError, Placement, Stitch, Wrap

M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # GarmentCode (Y up) -> ours (Z up)
PASS_THROUGH = ("parameters", "parameter_order", "constraints")
STANDARD_PROPERTIES = ("curvature_coords", "normalize_panel_translation", "normalized_edge_loops", "units_in_meter")



def gc_rotation_to_matrix(deg) -> np.ndarray:
    """GarmentCode's panel rotation (degrees a, b, c) -> R = Rz(c) Ry(b) Rx(a): rotations about the
    fixed x, then y, then z axes, as its loader and box-mesh builder apply them (Maya's xyz order)."""
    return euler_to_matrix(np.deg2rad(np.asarray(deg, np.float64))[::-1], "ZYX")


def matrix_to_gc_rotation(R) -> np.ndarray:
    """The inverse of gc_rotation_to_matrix (at gimbal lock all of a -+ c goes into a), degrees (3,)."""
    return np.rad2deg(matrix_to_euler(R, "ZYX"))[::-1]

def rel_control(p0, p1, c) -> list[float]:
    """Absolute control point -> GarmentCode edge-frame coordinates [along, across]."""
    e = np.asarray(p1, float) - np.asarray(p0, float)
    q = np.asarray(c, float) - np.asarray(p0, float)
    L2 = float(e @ e)
    return [float(q @ e / L2), float((e[0] * q[1] - e[1] * q[0]) / L2)]


def abs_control(p0, p1, r) -> tuple[float, float]:
    """GarmentCode edge-frame coordinates -> absolute control point (inverse of rel_control)."""
    p0, e = np.asarray(p0, float), np.asarray(p1, float) - np.asarray(p0, float)
    return tuple(p0 + float(r[0]) * e + float(r[1]) * np.array([-e[1], e[0]]))


def _fail(panel, edge, msg):
    """A PatternError naming the panel/edge and, in brackets, the JSON field to fix."""
    where = f"panel '{panel}'" + (f" edge {edge}" if edge is not None else "")
    field = f"pattern.panels['{panel}']" + (f".edges[{edge}]" if edge is not None else "")
    return PatternError(f"{where}: {msg} [{field}]", [(panel, edge, msg)])


def _stitch_fail(k: int, msg: str, issue=None):
    return PatternError(f"stitch {k}: {msg} [pattern.stitches[{k}]]", [issue or (None, None, msg)])


def _points(value, n: int | None, what: str, panel, edge=None) -> np.ndarray:
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        raise _fail(panel, edge, f"{what} must be numbers, got {value!r}") from None
    if a.ndim == 1 and a.size == 2:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 2 or (n is not None and len(a) != n) or not np.isfinite(a).all():
        raise _fail(panel, edge, f"{what} must be {n or 'a list of'} [x, y] pair(s), got {value!r}")
    return a


def _edge(c, p0, p1, label: str, units: float, absolute: bool, panel, i) -> Edge:
    """Our Edge from a GarmentCode curvature entry (p0, p1 already in metres)."""
    if c is None:
        return Edge("line", (), label)
    if isinstance(c, (list, tuple)):  # 2021 form: one quadratic control point
        q = _points(c, 1, "curvature", panel, i)[0]
        return Edge("quadratic", (tuple(q / units) if absolute else abs_control(p0, p1, q),), label)
    if not isinstance(c, Mapping) or "type" not in c or "params" not in c:
        raise _fail(panel, i, f"curvature must be [x, y] or {{'type', 'params'}}, got {c!r}")
    kind, params = c["type"], c["params"]
    if kind in ("quadratic", "cubic"):
        q = _points(params, 1 if kind == "quadratic" else 2, f"{kind} params", panel, i)
        return Edge(kind, tuple(abs_control(p0, p1, x) for x in q), label)
    if kind == "circle":
        try:
            radius, large, right = (float(params[0]), bool(params[1]), bool(params[2]))
            mid = curves.arc_from_radius_flags(p0, p1, radius / units, large, right)
        except (TypeError, ValueError, IndexError) as e:
            raise _fail(panel, i, f"circle params must be [radius, large_arc, right]: {e}") from None
        return Edge("arc", (tuple(mid),), label)
    raise _fail(panel, i, f"unknown curvature type {kind!r} (quadratic, cubic or circle)")


def _loop_order(edges: list, n_vertices: int, panel) -> list[int]:
    """Edge indices in loop order starting from edge 0 (files may list them out of order)."""
    ends = []
    for i, e in enumerate(edges):
        if not isinstance(e, Mapping) or "endpoints" not in e:
            raise _fail(panel, i, "an edge needs 'endpoints'")
        ep = e["endpoints"]
        if (not isinstance(ep, (list, tuple)) or len(ep) != 2 or not all(isinstance(v, int) for v in ep)
                or not all(0 <= v < n_vertices for v in ep)):
            raise _fail(panel, i, f"endpoints must be two vertex indices in [0, {n_vertices}), got {ep!r}")
        ends.append(tuple(ep))
    if len(ends) < 2:
        raise _fail(panel, None, f"an outline needs at least 2 edges, got {len(ends)}")
    starts = {}
    for i, (a, _) in enumerate(ends):
        if a in starts:
            raise _fail(panel, i, f"edges {starts[a]} and {i} both start at vertex {a}: not one closed loop")
        starts[a] = i
    order, i = [], 0
    while True:
        order.append(i)
        nxt = starts.get(ends[i][1])
        if nxt is None:
            raise _fail(panel, i, f"no edge starts where edge {i} ends (vertex {ends[i][1]}): the outline is open")
        if nxt == 0:
            break
        if nxt in order:
            raise _fail(panel, nxt, "edges loop back before closing the outline")
        i = nxt
    if len(order) != len(edges):
        missing = sorted(set(range(len(edges))) - set(order))
        raise _fail(panel, missing[0], "edge is not part of the panel's single outline loop")
    return order


def _placement(ps: Mapping, units: float, name) -> Placement:
    ext = ps.get("nabc")
    if isinstance(ext, Mapping) and "placement" in ext:
        pl = dict(ext["placement"])
        wrap = pl.pop("wrap", None)
        try:
            return Placement(**pl, wrap=Wrap(**wrap) if wrap else None)
        except (TypeError, ValueError) as e:
            raise _fail(name, None, f"bad nabc placement: {e}") from None
    rot = np.asarray(ps.get("rotation", [0, 0, 0]), float)
    t = np.asarray(ps.get("translation", [0, 0, 0]), float)
    if t.shape != (3,) or rot.size not in (3, 9):
        raise _fail(name, None, "translation must be 3 numbers and rotation 3 Euler angles (deg) or a 3x3 matrix")
    R = gc_rotation_to_matrix(rot) if rot.size == 3 else rot.reshape(3, 3)
    return Placement(frame="body", anchor=None, rotation=tuple(matrix_to_rotvec(M @ R)),
                     translation=tuple(M @ t / units))


def _panel(name: str, ps, units: float, absolute: bool) -> tuple[Panel, dict[int, int]]:
    if not isinstance(ps, Mapping) or "vertices" not in ps or "edges" not in ps:
        raise _fail(name, None, "a panel needs 'vertices' and 'edges'")
    verts = _points(ps["vertices"], None, "vertices", name) / units
    edges = list(ps["edges"])
    order = _loop_order(edges, len(verts), name)
    new_edges, new_verts = [], []
    for i in order:
        a, b = edges[i]["endpoints"]
        label = edges[i].get("label", "")
        new_edges.append(_edge(edges[i].get("curvature"), verts[a], verts[b], str(label), units, absolute, name, i))
        new_verts.append(tuple(verts[a]))
    panel = Panel(name=name, vertices=tuple(new_verts), edges=tuple(new_edges),
                  placement=_placement(ps, units, name), label=str(ps.get("label", "")))
    return panel, {old: new for new, old in enumerate(order)}


def _side(k: int, side, panels: Mapping[str, dict[int, int]]) -> EdgeRef:
    if not isinstance(side, Mapping) or "panel" not in side or "edge" not in side:
        raise _stitch_fail(k, f"each side needs 'panel' and 'edge', got {side!r}")
    name, edge = side["panel"], side["edge"]
    if name not in panels:
        raise _stitch_fail(k, f"missing panel '{name}' (the file's panels: {sorted(panels)})",
                           (name, edge, "missing panel"))
    if not isinstance(edge, int) or edge not in panels[name]:
        raise _stitch_fail(k, f"panel '{name}' has no edge {edge!r} (it has edges 0..{len(panels[name]) - 1})",
                           (name, edge if isinstance(edge, int) else None, "missing edge"))
    return EdgeRef(name, panels[name][edge])


def _stitch(k: int, s, panels) -> Stitch:
    if isinstance(s, Mapping) and "from" in s and "to" in s:  # 2021 template form
        to = s["to"]
        if isinstance(to, (list, tuple)):
            if len(to) != 1:
                raise _stitch_fail(k, "1-to-many stitches are not supported: split 'to' into one stitch per edge")
            to = to[0]
        return Stitch(_side(k, s["from"], panels), _side(k, to, panels), True)
    if isinstance(s, (list, tuple)) and len(s) in (2, 3):
        flag = s[2] if len(s) == 3 else None
        if flag not in (None, "right_wrong"):
            raise _stitch_fail(k, f"unknown stitch flag {flag!r} (only 'right_wrong' is known)")
        return Stitch(_side(k, s[0], panels), _side(k, s[1], panels), flag is None)
    raise _stitch_fail(k, f"expected [side, side] or {{'from', 'to'}}, got {s!r}")


def from_garmentcode(spec: Mapping[str, Any], source: str | None = None) -> Pattern:
    """Our Pattern (metres, Z up) from a GarmentCode specification dict (either version).

    `source` (the file's path) names the input in error messages and, for files without our
    extension block, the pattern."""
    try:
        return _from_garmentcode(spec, source)
    except PatternError as e:  # every message starts with the file it is about
        where = f"GarmentCode file '{source}'" if source else "GarmentCode specification"
        raise PatternError(f"{where}: {e}", e.issues) from None


def _from_garmentcode(spec, source) -> Pattern:
    if not isinstance(spec, Mapping) or not isinstance(spec.get("pattern"), Mapping):
        raise PatternError("not a GarmentCode specification: no 'pattern' block "
                           "(expected {'pattern': {'panels': ..., 'stitches': ...}, 'properties': ...})")
    pat, props = spec["pattern"], dict(spec.get("properties") or {})
    units = float(props.get("units_in_meter", 100.0))  # the 2021 templates omit it and use cm
    absolute = props.get("curvature_coords", "relative") == "absolute"
    pspec = pat.get("panels")
    if not isinstance(pspec, Mapping) or not pspec:
        raise PatternError("'pattern.panels' must be a non-empty mapping of panel name -> panel")
    order = [n for n in (pat.get("panel_order") or []) if n in pspec]
    order += [n for n in pspec if n not in order]
    panels, maps = [], {}
    for name in order:
        p, maps[name] = _panel(name, pspec[name], units, absolute)
        panels.append(p)
    stitches = tuple(_stitch(k, s, maps) for k, s in enumerate(pat.get("stitches") or []))
    ext = spec.get("nabc") if isinstance(spec.get("nabc"), Mapping) else {}
    meta = dict(ext.get("meta", {}))
    gc = {k: spec[k] for k in PASS_THROUGH if spec.get(k)}
    extra = {k: v for k, v in props.items() if k not in STANDARD_PROPERTIES}
    if extra:
        gc["properties"] = extra
    if gc:
        meta["garmentcode"] = gc
    name = ext.get("name") or (Path(source).stem if source else "")
    pattern = Pattern(name=name, panels=tuple(panels), stitches=stitches,
                      garment_type=ext.get("garment_type", ""), design=dict(ext.get("design", {})),
                      measurements=dict(ext.get("measurements", {})), meta=meta)
    pattern, facing = normalise_facing(pattern)
    pattern, merged = merge_tiny_edges(pattern)
    if facing or merged:
        pattern = dataclasses.replace(pattern, meta={**pattern.meta, "import_fixes": facing + merged})
    return pattern
