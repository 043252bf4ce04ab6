"""Interchange with GarmentCode's pattern-specification JSON (import and export).

What the format says (read from GarmentCode's pygarment sources and the commented template of the
2021 sewing-pattern dataset, Garment-Pattern-Generator):
- `pattern.panels` maps a name to {"vertices": [[x, y], ...], "edges": [{"endpoints": [i, j],
  "curvature"?, "label"?}, ...], "translation": [x, y, z], "rotation": [a, b, c], "label"?}; edges
  form a closed directed loop, counter-clockwise seen from outside.
- Units: `properties.units_in_meter` (100 = centimetres, the default of both versions). World
  frame Y up, Z forward (the body's front), X the body's left. Ours: Z up, -Y forward, so
  ours = M @ theirs with M = rotation by +90 deg about X, and metres.
- rotation: Euler degrees applied as Rz(c) Ry(b) Rx(a) by the loader and box-mesh builder.
- curvature, old form (2021 dataset, still read by GarmentCode): [x, y], the control point of a
  quadratic Bezier in the edge frame (start + x (end-start) + y perp(end-start), perp rotating
  +90 deg), or absolute panel coordinates if `properties.curvature_coords == "absolute"`.
  New form: {"type": "quadratic", "params": [[x, y]]}, {"type": "cubic", "params": [[x1, y1],
  [x2, y2]]} (relative, same frame), {"type": "circle", "params": [radius, large_arc, right]}.
- stitches: [[{"panel", "edge"}, {"panel", "edge"}], ...], optionally with a third element
  "right_wrong" (start joins start); the 2021 templates write {"from": ..., "to": ...}. Default
  seams join one edge's end to the other's start (our `reversed=True`).
- The 2021 templates add "parameters", "parameter_order" (and "constraints"); we keep them in
  `Pattern.meta["garmentcode"]` and write them back unchanged.
Our own placement (frame, anchor, wrap) and design travel in an extra "nabc" block so that export
then import is lossless; GarmentCode ignores it.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import curves
from .frames import complete_landmarks, nominal_landmarks, panel_transform
from .gc_import import M, from_garmentcode, matrix_to_gc_rotation, rel_control
from .model import Panel, Pattern, PatternError

__all__ = ["from_garmentcode", "read_garmentcode", "to_garmentcode", "write_garmentcode"]

def _edge_to_gc(panel: Panel, i: int, scale: float) -> dict:
    e = panel.edges[i]
    p0, p1 = panel.edge_endpoints(i)
    out: dict[str, Any] = {"endpoints": [i, (i + 1) % len(panel.vertices)]}
    if e.kind in ("quadratic", "cubic"):
        out["curvature"] = {"type": e.kind, "params": [rel_control(p0, p1, c) for c in e.controls]}
    elif e.kind == "arc":
        r, large, right = curves.arc_to_radius_flags(p0, e.controls[0], p1)
        out["curvature"] = {"type": "circle", "params": [r * scale, int(large), int(right)]}
    if e.label:
        out["label"] = e.label
    return out


def to_garmentcode(pattern: Pattern, landmarks: Mapping[str, Any] | None = None, *,
                   extension: bool = True, units_in_meter: float = 100.0) -> dict[str, Any]:
    """GarmentCode specification dict of `pattern` (current format, centimetres by default).

    Panels are placed with `landmarks` (a body's), else with nominal landmarks from the pattern's
    measurements. `extension=False` leaves out our "nabc" block (pure GarmentCode output)."""
    lm = complete_landmarks(landmarks) if landmarks is not None else (
        nominal_landmarks(pattern.measurements) if pattern.measurements else None)
    s = float(units_in_meter)
    panels = {}
    for p in pattern.panels:
        try:
            Q, T = panel_transform(p.placement, lm)
        except KeyError as e:
            raise PatternError(f"panel '{p.name}': {e.args[0]}", [(p.name, None, str(e))]) from e
        gp: dict[str, Any] = {
            "translation": (s * (M.T @ T)).tolist(), "rotation": matrix_to_gc_rotation(M.T @ Q).tolist(),
            "vertices": (s * np.asarray(p.vertices)).tolist(),
            "edges": [_edge_to_gc(p, i, s) for i in range(len(p.edges))]}
        if p.label:
            gp["label"] = p.label
        if extension:
            gp["nabc"] = {"placement": dataclasses.asdict(p.placement)}
        panels[p.name] = gp
    stitches = []
    for st in pattern.stitches:
        pair = [{"panel": st.a.panel, "edge": st.a.edge}, {"panel": st.b.panel, "edge": st.b.edge}]
        stitches.append(pair if st.reversed else pair + ["right_wrong"])
    gc_meta = dict(pattern.meta.get("garmentcode", {}))
    spec: dict[str, Any] = {
        "pattern": {"panels": panels, "stitches": stitches, "panel_order": [p.name for p in pattern.panels]},
        "properties": {**gc_meta.get("properties", {}), "curvature_coords": "relative",
                       "normalize_panel_translation": False, "normalized_edge_loops": True,
                       "units_in_meter": s},
        "parameters": gc_meta.get("parameters", {}), "parameter_order": gc_meta.get("parameter_order", [])}
    if "constraints" in gc_meta:
        spec["constraints"] = gc_meta["constraints"]
    if extension:
        meta = {k: v for k, v in pattern.meta.items() if k != "garmentcode"}
        spec["nabc"] = {"name": pattern.name, "garment_type": pattern.garment_type, "design": dict(pattern.design),
                        "measurements": dict(pattern.measurements), "meta": meta}
    return json.loads(json.dumps(spec))


def write_garmentcode(pattern: Pattern, path, landmarks=None, **kw) -> Path:
    """Write `to_garmentcode` JSON to `path` (GarmentCode names these *_specification.json)."""
    path = Path(path)
    path.write_text(json.dumps(to_garmentcode(pattern, landmarks, **kw), indent=1))
    return path


def read_garmentcode(path) -> Pattern:
    """Read a GarmentCode specification or 2021 dataset template file (errors name `path`).
    Panels stay in the file's body frame: gc_frame.map_onto_body puts them on a body."""
    try:
        spec = json.loads(Path(path).read_text())
    except json.JSONDecodeError as e:
        raise PatternError(f"GarmentCode file '{path}': not JSON ({e}); fix the syntax at that line/column") from e
    return from_garmentcode(spec, source=str(path))

