"""Settings of the cloth simulator as frozen, keyword-only dataclasses (one doc per field), so a
DAG stage can embed them in its own config and key its results on them.

Units: metres, seconds, kilograms. A "frame" is `SolverConfig.frame_dt` of simulated time,
split into `substeps` solver steps; budgets and settling are counted in frames.
"""
from __future__ import annotations

from dataclasses import dataclass

from core.config import doc_field


@dataclass(frozen=True, kw_only=True)
class ClothMaterial:
    """Fabric (VBD membrane + discrete-shell bending). Defaults: a light cotton jersey."""

    density: float = doc_field("areal density (kg/m^2); cotton T-shirt jersey is 0.12-0.20", 0.15)
    stretch_ke: float = doc_field("membrane stiffness (VBD tri_ke, N/m): resists stretch and shear", 1.0e4)
    area_ka: float = doc_field("area stiffness (VBD tri_ka, N/m): resists area change", 1.0e4)
    stretch_kd: float = doc_field("membrane damping (VBD tri_kd, s): damps in-plane oscillation", 1.0e-5)
    bend_ke: float = doc_field("bending stiffness (VBD edge_ke, N m); 0 = no bending resistance", 5.0e-4)
    bend_kd: float = doc_field("bending damping (VBD edge_kd)", 1.0e-6)
    radius: float = doc_field("particle contact radius (m): cloth half-thickness seen by the body", 0.003)


@dataclass(frozen=True, kw_only=True)
class ContactConfig:
    """Cloth-body contact (penalty springs from the body mesh). With Newton's default stiffness
    (~1e3) the cloth sinks through the body; 1e4-1e5 with a ~1 cm detection band holds."""

    ke: float = doc_field("normal contact stiffness (N/m)", 5.0e4)
    kd: float = doc_field("normal contact damping (N s/m)", 1.0e-3)
    mu: float = doc_field("Coulomb friction of cloth on skin (cotton on skin is ~0.4-0.9; lower lets "
                          "skirts slide below the waist)", 0.8)
    margin: float = doc_field("body surface offset (m): cloth rests at radius + margin from the skin", 0.004)
    gap: float = doc_field("extra detection distance (m): particles up to radius + margin + gap away, "
                           "or that deep inside, get a contact", 0.02)
    friction_epsilon: float = doc_field("slip speed (m/s) below which friction ramps linearly (VBD regularisation); "
                                        "smaller = stickier, less creep", 1.0e-3)
    full_surface: bool = doc_field("also collide cloth edges and triangle interiors with the body (Newton's "
                                   "full-surface soft contact), not only cloth vertices", False)
    sew_mu: float = doc_field("friction while the seams close (0: panels slide over the body)", 0.0)


@dataclass(frozen=True, kw_only=True)
class SelfContactConfig:
    """Cloth-cloth contact (Newton VBD's vertex-triangle and edge-edge self-contact with
    divide-and-truncate steps, so layers that touch cannot pass through each other). It is on
    wherever folds can form (settling, lowering the arms, posing) and off while the seams close
    (stitched panel edges must be free to meet). Detection is grouped per world.

    Off by default (it costs 1.7-2.3x per frame); the drape stage's retry turns it on. It is for
    garments whose welded start is clean (skirts and dresses now sew without tangles): on a start
    that sewing left tangled it holds the tangles instead of letting gravity undo them, so it is
    skipped there (`max_start_tangle`)."""

    enabled: bool = doc_field("cloth self-contact after the seams are welded (settling, lowering the arms, "
                              "posing)", False)
    margin: float = doc_field("interaction distance (m): cloth layers rest about this far apart (a cloth "
                              "thickness of a few mm)", 0.003)
    gap: float = doc_field("extra detection distance (m) beyond the margin. Each step may move a vertex at "
                           "most ~0.4 (margin + gap), so this bounds the cloth's speed: at 2 mm (0.24 m/s at "
                           "dt = 1/120 s) raised arms outran a T-shirt's shoulders (14 vertices 15 mm inside); "
                           "at 10 mm (0.62 m/s) the cloth keeps up, at no extra cost", 0.010)
    detect_every: int = doc_field("re-detect contacts before every k-th VBD iteration (0: once per step, "
                                  "before and after the solver's initial guess)", 0)
    max_start_tangle: float = doc_field("self-contact is used only if every welded garment of the batch starts with at "
                                        "most this many intersecting triangle pairs per triangle: on a start "
                                        "tangled by sewing it locks the tangles and pushes cloth into the body "
                                        "(measured on sampled T-shirts: 0.07 -> 0.08 and 20 vertices inside)", 0.005)
    vertex_buffer: int = doc_field("self-contact pairs kept per vertex (more are dropped)", 32)
    edge_buffer: int = doc_field("self-contact pairs kept per edge (more are dropped)", 64)


@dataclass(frozen=True, kw_only=True)
class SolverConfig:
    """Time stepping (Newton's VBD solver)."""

    frame_dt: float = doc_field("simulated seconds per frame", 1.0 / 60.0)
    substeps: int = doc_field("solver steps per frame (dt = frame_dt / substeps; 2 -> dt 1/120 s). VBD converges "
                              "slowly on the global modes of a large mesh: at 2 a skirt of 1.5 cm edges released at "
                              "the waist slides over the hips, at 4 it holds, at twice the cost (so the waistband "
                              "stays attached instead: PinConfig.hold_labels)", 2)
    long_substeps: int = doc_field("substeps for a garment held at the waist (pinned labels) whose cloth hangs more "
                                   "than `long_drop` below the hold: at 2 a trouser's legs sag under gravity (VBD "
                                   "converges slowly on a long hanging mesh: 6 cm below the hold, the hem pooled on "
                                   "the feet into 0.13 intersecting pairs per triangle), at 4 they hang true (0.012, "
                                   "mean stretch 1.008)", 4)
    long_drop: float = doc_field("how far (m) below its waist hold a garment's cloth must reach to get "
                                 "`long_substeps` (trousers reach 0.8-1.5 m, shorts and most skirts 0.3-0.6 m)", 0.7)
    iterations: int = doc_field("VBD Gauss-Seidel iterations per step", 10)
    gravity: float = doc_field("gravity (m/s^2, along -Z) after the seams are closed", 9.81)
    air_damping: float = doc_field("velocity damping (1/s) after the seams are closed: v *= exp(-c dt) per step; "
                                   "stands in for air drag so loose cloth stops swinging within the budget", 3.0)


@dataclass(frozen=True, kw_only=True)
class SewConfig:
    """Seam closing: zero-length springs between stitched vertices, without gravity, then weld."""

    spring_ke: float = doc_field("stitch spring stiffness (N/m); stiffer pulls seams through the body", 3.0e3)
    spring_kd: float = doc_field("stitch spring damping (N s/m)", 1.0)
    close_frames: int = doc_field("frames over which the stitch rest length shrinks linearly to 0 "
                                  "(a gradual pull keeps panels from snapping through the body)", 30)
    max_frames: int = doc_field("frame budget of the sewing phase", 90)
    damping: float = doc_field("velocity damping (1/s) while the seams close, as SolverConfig.air_damping: a "
                               "box mesh starts strained (a panel wrapped around a tapering leg is sheared), and "
                               "undamped it springs back past its rest shape into crumples within a few frames", 30.0)
    weld_tolerance: float = doc_field("weld once every stitched pair is closer than this fraction of the median "
                                      "rest edge length (contact keeps coarse seams about an edge apart)", 1.0)
    shoulder_deg: float = doc_field("arms raised by this much (deg) while sewing, so the armpit seams meet "
                                    "outside the body (needs a posable body; 0: sew in the canonical pose)", 25.0)
    smooth_weights: int = doc_field("neighbour-averaging rounds of the cloth's skinning weights for the sewing pose", 50)
    lower_frames: int = doc_field("frames to bring the arms back to the canonical pose after welding", 30)
    max_tangle: float = doc_field("a welded garment with more intersecting triangle pairs per triangle than this "
                                  "(10x the gate's 0.03) fails at once, before settling: a start that tangled is "
                                  "a placement problem no retry cures (measured: an imported skirt at 1.7 ran "
                                  "1,677 s of retry and ended unsettled)", 0.3)


@dataclass(frozen=True, kw_only=True)
class PinConfig:
    """Attachments to the skin: vertices on the named edges are held by springs to anchors on the
    skin next to them, and the anchors move with the body (arms lowering, posing).

    `labels` are pinned firmly while the seams close and the garment first settles (a skirt's
    waistband drawn onto the waist), then let go at `release_frame`; those also in `hold_labels`
    stay attached by a soft spring for the rest of the drape and through posing. Why: a fitted or
    elastic waistband stays up by its grip, but at 2 VBD substeps x 10 iterations the solver does
    not converge the waist's hoop stretch (its global mode), so a skirt released at the waist
    slides over the hips whatever the fabric's stiffness (measured: the waist ring stretches
    1.05 -> 1.30 of its rest length in 15 frames; only friction 3 or 4+ substeps hold it).
    GarmentCodeData's simulator attaches skirt and trouser waistbands to the body for the same
    reason."""

    labels: tuple[str, ...] = doc_field("edge labels to pin (e.g. 'waist'; a waistband's top edge is "
                                        "'waistband'); empty: none", ("waist", "waistband"))
    ke: float = doc_field("pin spring stiffness (N/m); must beat the elastic pull of a loosely placed panel", 1.0e4)
    release_frame: int = doc_field("frames after the start of the gravity phase at which pins let go", 30)
    hold_labels: tuple[str, ...] = doc_field("edge labels that stay attached after the release and while posing "
                                             "(a waistband's grip); empty: every pin lets go", ("waist", "waistband"))
    hold_ke: float = doc_field("stiffness (N/m) of the attachments that stay: soft enough that the band "
                               "settles into its own shape, firm enough that it does not slide", 1.0e3)
    tethers: bool = doc_field("long-range tethers from the hold for a garment that hangs long below it "
                              "(`solver.long_drop`): no vertex gets farther from the held edge than its rest "
                              "geodesic distance plus `tether_slack` (pipeline.sim.tethers: the solver's sag)", True)
    tether_slack: float = doc_field("stretch a tether allows before it acts (fraction of the rest distance)", 0.02)


@dataclass(frozen=True, kw_only=True)
class SettleConfig:
    """When a drape counts as settled, and its budgets."""

    max_frames: int = doc_field("frame budget after sewing (gravity phase); a knee-length A-line skirt of 1.5 cm "
                                "edges settles at ~160, a T-shirt at ~100", 200)
    min_frames: int = doc_field("frames before settling is checked (let the garment drop first)", 30)
    speed: float = doc_field("a vertex is moving if it travels more than this per frame (m)", 5.0e-4)
    moving_fraction: float = doc_field("settled when fewer than this fraction of vertices move", 0.01)
    window: int = doc_field("... for this many consecutive frames", 5)


@dataclass(frozen=True, kw_only=True)
class ResolveConfig:
    """Collision resolution before the gate (`pipeline.sim.resolve`): vertices that end inside the
    body are pushed out along the body normal, then the garment settles a few frames with contact
    on. Draping and posing both run it; the gate itself stays strict."""

    enabled: bool = doc_field("run the pass (off: the gate sees the cloth as the frame loop left it)", True)
    rounds: int = doc_field("push-and-settle rounds at most; vertices still inside after the last one get "
                            "a last push without settling", 2)
    frames: int = doc_field("frames settled after each push (static body, contact, gravity, the waist's hold)", 10)
    offset: float | None = doc_field("distance (m) from the skin a pushed vertex is put at; None: the cloth's "
                                     "contact distance, ClothMaterial.radius + ContactConfig.margin", None)
    pull_ke: float = doc_field("stiffness (N/m) of the springs that draw the inside vertices to their pushed "
                               "positions during a round's settle (as PinConfig.ke: firm enough to beat the cloth "
                               "around them)", 1.0e4)


@dataclass(frozen=True, kw_only=True)
class GuardConfig:
    """Explosion / NaN detection: the run stops early and reports a failure reason."""

    max_speed: float = doc_field("largest plausible vertex speed (m/s)", 20.0)
    max_extent: float = doc_field("the cloth may reach this far (m) outside the body's bounding box", 1.0)


@dataclass(frozen=True, kw_only=True)
class DrapeConfig:
    """Everything `drape` needs besides its inputs."""

    cloth: ClothMaterial = doc_field("fabric", default_factory=ClothMaterial)
    contact: ContactConfig = doc_field("cloth-body contact", default_factory=ContactConfig)
    self_contact: SelfContactConfig = doc_field("cloth-cloth contact", default_factory=SelfContactConfig)
    solver: SolverConfig = doc_field("time stepping", default_factory=SolverConfig)
    sew: SewConfig = doc_field("seam closing", default_factory=SewConfig)
    pins: PinConfig = doc_field("temporary attachments", default_factory=PinConfig)
    settle: SettleConfig = doc_field("settling detection and budgets", default_factory=SettleConfig)
    guard: GuardConfig = doc_field("explosion detection", default_factory=GuardConfig)
    resolve: ResolveConfig = doc_field("collision resolution before the gate", default_factory=ResolveConfig)

    def __post_init__(self) -> None:
        s = self.solver
        if s.frame_dt <= 0 or s.substeps < 1 or s.iterations < 1 or s.long_substeps < 1 or s.long_drop < 0:
            raise ValueError("solver: frame_dt > 0, substeps >= 1, long_substeps >= 1, long_drop >= 0 and "
                             "iterations >= 1 are required")
        if (self.sew.close_frames < 1 or self.sew.max_frames < self.sew.close_frames or self.sew.damping < 0
                or self.sew.max_tangle < 0):
            raise ValueError("sew: 1 <= close_frames <= max_frames, damping >= 0 and max_tangle >= 0 are required")
        if self.settle.window < 1 or self.settle.max_frames < 1:
            raise ValueError("settle: window >= 1 and max_frames >= 1 are required")
        r = self.resolve
        if r.rounds < 0 or r.frames < 0 or (r.offset is not None and r.offset < 0) or r.pull_ke < 0:
            raise ValueError("resolve: rounds >= 0, frames >= 0, pull_ke >= 0 and offset >= 0 (or None) are required")
        if min(self.cloth.density, self.cloth.radius, self.contact.ke) <= 0:
            raise ValueError("cloth density, radius and contact ke must be > 0")
        sc = self.self_contact
        if (sc.margin <= 0 or sc.gap < 0 or sc.detect_every < 0 or min(sc.vertex_buffer, sc.edge_buffer) < 1
                or sc.max_start_tangle < 0):
            raise ValueError("self_contact: margin > 0, gap >= 0, detect_every >= 0 and buffers >= 1 are required")


def with_self_contact(cfg: DrapeConfig) -> DrapeConfig:
    """`cfg` with cloth self-contact enabled (everything else unchanged)."""
    from dataclasses import replace

    return replace(cfg, self_contact=replace(cfg.self_contact, enabled=True))


@dataclass(frozen=True, kw_only=True)
class PoseConfig:
    """Posing a draped garment: the body moves from the canonical pose to each target pose."""

    frames: int = doc_field("least frames of body motion from one pose to the next (slerp per joint); a "
                            "motion is played over more where the skin under the garment would move faster "
                            "than max_skin_speed", 40)
    max_skin_speed: float = doc_field(
        "peak speed (m/s) of the skin under the garment during a motion. Cloth self-contact keeps layers "
        "apart only up to ~0.6 m/s (SelfContactConfig.gap); raising the arms in 40 frames moves a T-shirt's "
        "skin at 0.98 m/s and its folds passed through each other (0.23 intersecting pairs per triangle at "
        "the gate, self-contact on); over 120 frames (0.33 m/s) at most 0.005 through the motion (issue 30's "
        "note)", 0.3)
    max_motion_frames: int = doc_field("most frames a motion may take (the frame budget's bound)", 240)
    settle_frames: int = doc_field("frame budget to settle at each target pose (an A-line skirt stops swinging "
                                   "~65 frames after a walk)", 100)
    min_settle_frames: int = doc_field("frames held at each target before settling is checked", 10)
    from_canonical: bool = doc_field("start every target from the canonical drape (True) or continue "
                                     "from the previous target pose (False, cheaper, path-dependent)", True)
    drape: DrapeConfig = doc_field("material, contact, solver, settling and guards",
                                   default_factory=DrapeConfig)

    def __post_init__(self) -> None:
        if self.frames < 1 or self.max_motion_frames < self.frames or self.max_skin_speed <= 0:
            raise ValueError("pose: frames >= 1, max_motion_frames >= frames and max_skin_speed > 0 are required "
                             f"(got {self.frames}, {self.max_motion_frames}, {self.max_skin_speed})")
        if self.settle_frames < 0 or self.min_settle_frames < 0:
            raise ValueError("pose: settle_frames and min_settle_frames must be >= 0")


@dataclass(frozen=True, kw_only=True)
class QualityThresholds:
    """Limits `check_quality` applies to the metrics of a drape or posed frame."""

    max_penetrating: int = doc_field("cloth vertices inside the body (winding number > 0.5)", 0)
    max_depth: float = doc_field("deepest penetrating vertex (m)", 0.0)
    max_crossing_edges: int = doc_field("cloth edges passing through the body with both ends outside", 0)
    max_self_intersection_ratio: float = doc_field("intersecting pairs of non-adjacent cloth triangles per "
                                                   "triangle (self-contact is off: folds may interpenetrate a little)", 0.03)
    max_stretch: float = doc_field("largest edge length / rest length (welded armpit corners reach ~1.4-1.6)", 1.75)
    max_mean_stretch: float = doc_field("mean edge length / rest length", 1.1)
    max_seam_gap: float = doc_field("largest stitched-pair distance before welding (m)", 0.025)
    max_drop: float = doc_field("how far the garment's top may slide down from where it was placed (m): "
                                "a skirt that slipped over the hips drops 0.4-0.9 m; one settling from the waist "
                                "onto the hips about 0.1-0.15 m", 0.2)
    require_settled: bool = doc_field("an unsettled run fails", True)
