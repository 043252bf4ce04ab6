"""The sewing-pattern data model: panels, edges, placements and stitches (JSON-serialisable).

Units and frames (DESIGN.md section 3): metres; the body frame is Z up, -Y forward, +X the body's
left. A panel is a closed 2-D outline in its own (u, v) plane, traced counter-clockwise when seen
from outside the garment, so the panel normal u x v points away from the body. Edge `i` of a panel
runs from `vertices[i]` to `vertices[(i + 1) % n]`; curved edges keep their control points in the
same absolute 2-D panel coordinates as the vertices.

A panel's 3-D placement is relative to body landmarks: a named frame (built from landmarks, e.g.
`arm_l` follows the left arm) gives orientation, an anchor landmark gives the origin, and
`p = landmarks[anchor] + F @ (translation + R @ (u, v, 0))` with `F` the frame axes and `R` the
panel rotation (a rotation vector, radians, in frame coordinates). `wrap` tells the box-mesh stage
how to bend the flat panel around the frame's body part.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Mapping

EDGE_KINDS = {"line": 0, "quadratic": 1, "cubic": 2, "arc": 1}  # kind -> number of control points
WRAP_KINDS = ("revolve", "cone")
SCHEMA = "nabc.pattern/1"

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class PatternError(ValueError):
    """An invalid or unreadable pattern. `issues` lists (panel, edge, message) triples; panel/edge
    are None where the problem is not tied to one."""

    def __init__(self, message: str, issues: list[tuple[str | None, int | None, str]] | None = None):
        super().__init__(message)
        self.issues = issues if issues is not None else [(None, None, message)]


@dataclass(frozen=True)
class Edge:
    """One outline edge. `kind`: line | quadratic (1 control) | cubic (2 controls) | arc (1 control:
    the point on the circular arc halfway along it). `controls` are absolute 2-D panel coordinates
    (metres). `label` names the garment feature (waist, collar, hem, cuff, armhole, side, ...)."""

    kind: str = "line"
    controls: tuple[Vec2, ...] = ()
    label: str = ""

    def __post_init__(self):
        if self.kind not in EDGE_KINDS:
            raise PatternError(f"unknown edge kind {self.kind!r} (one of {sorted(EDGE_KINDS)})")
        if len(self.controls) != EDGE_KINDS[self.kind]:
            raise PatternError(f"a {self.kind} edge takes {EDGE_KINDS[self.kind]} control point(s), "
                               f"got {len(self.controls)}")
        object.__setattr__(self, "controls", tuple(_vec(c, 2) for c in self.controls))


@dataclass(frozen=True)
class Wrap:
    """How the box mesh bends a panel around its frame's body part.

    kind "revolve": a surface of revolution about the part axis (cylinder-like, radius per height
    from the body plus clearance); `max_angle` (radians) caps the angle one panel may span.
    kind "cone": an isometric cone about the axis for sector-shaped panels (flared skirts): `apex`
    is the sector centre in 2-D panel coordinates, `total_angle` the summed sector angle of all
    panels that close around the body (2 pi for a full circle skirt). `clearance` (m, revolve):
    the gap kept to the body, None for the box mesh's default; a panel drafted close to the body
    (a pencil skirt's hips plus 6%) needs a small one, or its side seams start centimetres apart.
    `crotch` (revolve, leg frames only): (v_top, v_crotch), the panel heights between which a
    trouser panel turns from wrapping the pelvis (above v_top: its inner edge on the body's
    midline, the four leg panels closing around the hips at rest size) to wrapping its own leg
    (below v_crotch: each row wrapped from the leg's innermost point)."""

    kind: str = "revolve"
    max_angle: float = 2.5
    apex: Vec2 | None = None
    total_angle: float | None = None
    clearance: float | None = None
    crotch: Vec2 | None = None

    def __post_init__(self):
        if self.kind not in WRAP_KINDS:
            raise PatternError(f"unknown wrap kind {self.kind!r} (one of {WRAP_KINDS})")
        if self.kind == "cone" and (self.apex is None or not self.total_angle or self.total_angle <= 0):
            raise PatternError("a cone wrap needs an apex and a positive total_angle")
        if self.apex is not None:
            object.__setattr__(self, "apex", _vec(self.apex, 2))
        if self.clearance is not None and not 0.0 <= self.clearance <= 0.2:
            raise PatternError(f"wrap clearance {self.clearance!r} m is outside [0, 0.2]")
        if self.crotch is not None:
            object.__setattr__(self, "crotch", _vec(self.crotch, 2))
            if self.kind != "revolve" or not self.crotch[0] > self.crotch[1]:
                raise PatternError(f"wrap crotch {self.crotch!r}: needs kind revolve and v_top > v_crotch")


@dataclass(frozen=True)
class Placement:
    """3-D placement relative to body landmarks (see the module docstring). `frame`: body | torso |
    arm_l | arm_r | leg_l | leg_r; `anchor`: a landmark name, or None for the frame's root
    (the body origin for frame "body"); `rotation`: rotation vector (radians, frame coordinates);
    `translation`: metres, frame coordinates, from the anchor."""

    frame: str = "body"
    anchor: str | None = None
    rotation: Vec3 = (0.0, 0.0, 0.0)
    translation: Vec3 = (0.0, 0.0, 0.0)
    wrap: Wrap | None = None

    def __post_init__(self):
        object.__setattr__(self, "rotation", _vec(self.rotation, 3))
        object.__setattr__(self, "translation", _vec(self.translation, 3))


@dataclass(frozen=True)
class Panel:
    """A flat piece of fabric: a closed outline (vertices (n, 2) metres, n edges) and its placement.
    `label` is a coarse body-part tag (body, arm, leg, waistband, cuff) as GarmentCode uses."""

    name: str
    vertices: tuple[Vec2, ...]
    edges: tuple[Edge, ...]
    placement: Placement = field(default_factory=Placement)
    label: str = ""

    def __post_init__(self):
        object.__setattr__(self, "vertices", tuple(_vec(v, 2) for v in self.vertices))
        object.__setattr__(self, "edges", tuple(self.edges))
        if len(self.vertices) != len(self.edges):
            raise PatternError(f"panel {self.name!r}: {len(self.vertices)} vertices but {len(self.edges)} edges "
                               "(edge i runs from vertex i to vertex i+1)", [(self.name, None, "vertex/edge count")])

    def edge_endpoints(self, i: int) -> tuple[Vec2, Vec2]:
        """Start and end vertex of edge `i`."""
        return self.vertices[i], self.vertices[(i + 1) % len(self.vertices)]


@dataclass(frozen=True)
class EdgeRef:
    """One side of a stitch: edge `edge` of panel `panel`."""

    panel: str
    edge: int


@dataclass(frozen=True)
class Stitch:
    """Sew edge `a` to edge `b`. `reversed=True` (the usual right-side-to-right-side seam of two
    outward-facing panels, GarmentCode's default) joins a's start to b's end; False joins start to
    start."""

    a: EdgeRef
    b: EdgeRef
    reversed: bool = True


@dataclass(frozen=True)
class Pattern:
    """A garment's sewing pattern. `design` and `measurements` record what it was made from;
    `meta` carries pass-through data (e.g. GarmentCode parameters) for lossless interchange."""

    name: str
    panels: tuple[Panel, ...]
    stitches: tuple[Stitch, ...] = ()
    garment_type: str = ""
    design: Mapping[str, Any] = field(default_factory=dict)
    measurements: Mapping[str, float] = field(default_factory=dict)
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "panels", tuple(self.panels))
        object.__setattr__(self, "stitches", tuple(self.stitches))

    def panel(self, name: str) -> Panel:
        """The panel called `name` (PatternError if absent)."""
        for p in self.panels:
            if p.name == name:
                return p
        raise PatternError(f"no panel named {name!r}", [(name, None, "missing panel")])

    @property
    def panel_names(self) -> list[str]:
        return [p.name for p in self.panels]

    # ---- JSON ----
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (lists, floats, strings), tagged with the schema name."""
        d = dataclasses.asdict(self)
        d["schema"] = SCHEMA
        return json.loads(json.dumps(d))  # tuples -> lists, a deep copy

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> "Pattern":
        """Inverse of `to_dict`; a malformed dict raises PatternError."""
        if d.get("schema", SCHEMA) != SCHEMA:
            raise PatternError(f"unknown pattern schema {d.get('schema')!r} (expected {SCHEMA})")
        try:
            panels = tuple(_panel_from_dict(p) for p in d["panels"])
            stitches = tuple(Stitch(EdgeRef(**s["a"]), EdgeRef(**s["b"]), bool(s.get("reversed", True)))
                             for s in d.get("stitches", ()))
        except PatternError:
            raise
        except (KeyError, TypeError, ValueError) as e:
            raise PatternError(f"malformed pattern dict: {e!r}") from e
        return Pattern(name=d.get("name", ""), panels=panels, stitches=stitches,
                       garment_type=d.get("garment_type", ""), design=dict(d.get("design", {})),
                       measurements=dict(d.get("measurements", {})), meta=dict(d.get("meta", {})))

    @staticmethod
    def from_json(text: str) -> "Pattern":
        return Pattern.from_dict(json.loads(text))


def _panel_from_dict(p: Mapping[str, Any]) -> Panel:
    name = p.get("name", "?")
    try:
        edges = tuple(Edge(kind=e.get("kind", "line"), controls=tuple(map(tuple, e.get("controls", ()))),
                           label=e.get("label", "")) for e in p["edges"])
        pl = dict(p.get("placement") or {})
        wrap = pl.pop("wrap", None)
        placement = Placement(**pl, wrap=Wrap(**wrap) if wrap else None)
        return Panel(name=name, vertices=tuple(map(tuple, p["vertices"])), edges=edges,
                     placement=placement, label=p.get("label", ""))
    except PatternError as e:
        raise PatternError(f"panel {name!r}: {e}", [(name, None, str(e))]) from e
    except (KeyError, TypeError, ValueError) as e:
        raise PatternError(f"panel {name!r}: malformed ({e!r})", [(name, None, repr(e))]) from e


def _vec(v, n: int) -> tuple:
    t = tuple(float(x) for x in v)
    if len(t) != n:
        raise PatternError(f"expected {n} coordinates, got {len(t)}: {v!r}")
    return t
