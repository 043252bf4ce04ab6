"""Draping a box mesh on a body: sew (zero gravity, arms raised), weld, lower the arms, settle.

Phases (per batch of garment-body worlds in one Newton model):
  1. Sewing pose: with a posable body the arms are raised by `sew.shoulder_deg` (the A-pose
     armpit is too tight for the four panel corners that meet there: pulled straight together
     they end up inside the arm); the box mesh follows by skinning (weights of the closest skin
     point). A static body is sewn as it is.
  2. Sew: stitched vertex pairs are pulled together by zero-length springs whose rest length
     shrinks linearly from the start gap to 0 over `sew.close_frames` frames, without gravity and
     with `contact.sew_mu` friction, so panels slide over the body; pins hold e.g. a waistband.
     It ends when every pair is closer than `sew.weld_tolerance` or after `sew.max_frames`.
  3. Weld: each group of stitched vertices becomes one vertex at the group's mean (weld map
     returned); the model is rebuilt on the welded garment (bending now spans the seams).
  4. Settle: gravity and friction on; the arms come down to the canonical pose over
     `sew.lower_frames` frames; pins let go after `pins.release_frame` frames; the run stops
     when the garment has settled (`SettleConfig`) or at the frame budget. Cloth self-contact
     (`SelfContactConfig`, off by default) acts in this phase only, and only on a welded start
     that sewing left untangled (tangles would be locked in): folds that form then cannot
     interpenetrate. A welded garment tangled far beyond the gate (`sew.max_tangle`) fails here,
     before settling: its placement is broken and no retry can settle it.
  5. Resolve (`pipeline.sim.resolve`): vertices left inside the body are pushed out along the
     body normal and the garment settles a few frames with contact on (`DrapeConfig.resolve`);
     its work is in the metrics (`resolve_*`).
Budgets count frames only, so a result is the same on a quiet or a busy machine; the wall-clock
safety net belongs to the DAG engine (the stage's `timeout_s`), whose expiry is a retryable failure.
Every frame is checked for NaN positions and explosions (speed or extent): a failing world is
reported with a reason (DrapeResult.failure) instead of raising.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .config import DrapeConfig, GuardConfig
from .garment import ClothMesh, from_box_mesh, validate_body, weld
from .motion import SimBody, interpolate_poses, play_and_settle, run_phase, skin_points, smooth_weights
from .holds import gravity_sim, held_stiffness, pin_vertices, skin_attachment, solver_for
from .resolve import resolve_batch

Progress = Callable[[str, int, dict], None]


@dataclass
class DrapeItem:
    """One garment-body pair: a BoxMesh-like object (vertices, faces, rest_uv, panel_id,
    stitch_pairs, edge_label, panel_names, label_names) placed around `body` at rest."""

    box: Any
    body: SimBody


@dataclass
class DrapeResult:
    """garment: the welded garment mesh, vertices = draped positions (M, 3) m on the canonical
    body, weld_map (N_box,) box vertex -> garment vertex; box_vertices (N_box, 3): the draped
    position of every box-mesh vertex; metrics: JSON-ready figures (frames, settled, seconds,
    seam gap); failure: None, or why the simulation stopped (NaN, explosion). Quality is judged
    separately (`pipeline.sim.quality`)."""

    garment: ClothMesh
    box_vertices: np.ndarray
    metrics: dict = field(default_factory=dict)
    failure: str | None = None

    @property
    def weld_map(self) -> np.ndarray:
        return self.garment.weld_map


def guard_failure(x: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray, g: GuardConfig) -> str | None:
    """Why positions x (N, 3) / velocities v (N, 3) look broken, or None; lo, hi: body bounds."""
    if not (np.isfinite(x).all() and np.isfinite(v).all()):
        return "nan: non-finite cloth positions or velocities"
    speed = float(np.sqrt((v * v).sum(1)).max())
    if speed > g.max_speed:
        return f"explosion: vertex speed {speed:.3g} m/s > {g.max_speed:g}"
    out = float(np.maximum(lo - x, x - hi).max())
    if out > g.max_extent:
        return f"explosion: cloth {out:.3g} m outside the body's bounding box (> {g.max_extent:g})"
    return None


class RunState:
    """Bookkeeping of a batch run across its phases: per-world failures (the first reason stays),
    guards, body bounds, progress reports and the elapsed seconds (reported only; nothing is
    decided by the clock)."""

    def __init__(self, bodies: Sequence[np.ndarray], guard: GuardConfig, progress: Progress | None = None) -> None:
        self.guard, self.progress = guard, progress
        self.t0 = time.perf_counter()
        self.failure: list[str | None] = [None] * len(bodies)
        self.bounds = [(b.min(0), b.max(0)) for b in bodies]

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def subset(self, ids: Sequence[int]) -> "RunState":
        """The record of worlds `ids` only (a phase simulating them as their own model); `merge`
        brings its failures back."""
        sub = RunState([], self.guard, self.progress)
        sub.t0, sub.failure, sub.bounds = self.t0, [self.failure[i] for i in ids], [self.bounds[i] for i in ids]
        return sub

    def merge(self, ids: Sequence[int], sub: "RunState") -> None:
        for i, why in zip(ids, sub.failure):
            self.failure[i] = why


def top_drop(start: np.ndarray, end: np.ndarray, fraction: float = 0.02) -> float:
    """How far (m) the top of a garment slid down: the mean height change of its highest
    `fraction` of box-mesh vertices (N, 3) from `start` (placed) to `end` (draped). A skirt whose
    waist slipped over the hips drops by decimetres; a garment resting where it was drafted to sit
    drops by about its placement clearance."""
    top = start[:, 2] >= np.quantile(start[:, 2], 1.0 - fraction)
    return float(start[top, 2].mean() - end[top, 2].mean())


def sewing_pose(shoulder_deg: float) -> np.ndarray:
    """theta (J, 3): the canonical pose with both upper arms raised by `shoulder_deg` degrees."""
    from model.body.poses import pose_from_dict

    return pose_from_dict({"left_shoulder": (0.0, -shoulder_deg, 0.0), "right_shoulder": (0.0, shoulder_deg, 0.0)})


FOREARM_JOINTS = ("left_elbow", "right_elbow", "left_wrist", "right_wrist")
ARM_JOINTS = ("left_shoulder", "right_shoulder") + FOREARM_JOINTS


def panel_aware_weights(weights: np.ndarray, cloth: ClothMesh) -> np.ndarray:
    """Sewing-pose skinning weights (N, J) (POSE_JOINTS columns) of a separate-panel cloth with
    the forearms' and hands' share removed from every panel that is not mostly on an arm.

    Why: a flared hem hangs next to the A-pose hands, so closest-skin weights would lift it with
    the raised arms and crumple the skirt before it is sewn. A panel is an arm panel when most of
    its vertices are weighted mostly to arm joints (sleeves); other panels keep their torso and
    upper-arm weights (a bodice's armhole still follows the shoulder), and a vertex left with no
    weight stays with the pelvis."""
    from model.body.spaces import POSE_JOINTS

    w = np.array(weights, np.float64)
    if w.shape[1] != len(POSE_JOINTS):
        return w
    arm = [POSE_JOINTS.index(j) for j in ARM_JOINTS]
    fore = [POSE_JOINTS.index(j) for j in FOREARM_JOINTS]
    vertex_panel = np.full(len(w), -1, np.int64)
    vertex_panel[cloth.faces] = cloth.face_panel[:, None]
    on_arm = np.isin(w.argmax(1), arm)
    for p in np.unique(vertex_panel[vertex_panel >= 0]):
        ids = vertex_panel == p
        if on_arm[ids].mean() < 0.5:
            w[np.ix_(ids, fore)] = 0.0
    total = w.sum(1, keepdims=True)
    empty = total[:, 0] < 1e-9
    w[empty, POSE_JOINTS.index("pelvis")], total[empty] = 1.0, 1.0
    return w / total


def _start(item: DrapeItem, cloth: ClothMesh, cfg: DrapeConfig) -> tuple[ClothMesh, np.ndarray, np.ndarray | None]:
    """(cloth at the sewing pose, body vertices there (V, 3), arm-lowering motion (K, V, 3) or None)."""
    body = item.body
    if not body.posable or cfg.sew.shoulder_deg == 0:
        return cloth, body.rest_vertices, None
    theta = sewing_pose(cfg.sew.shoulder_deg)
    path = interpolate_poses(theta, np.zeros_like(theta), cfg.sew.lower_frames)
    verts, transforms = body.pose(np.concatenate([theta[None], path]))
    weights = smooth_weights(panel_aware_weights(body.point_weights(cloth.vertices), cloth), cloth.faces,
                             cfg.sew.smooth_weights)
    moved = skin_points(cloth.vertices, weights, transforms[0])
    c = ClothMesh(moved, cloth.faces, cloth.face_uv, cloth.face_panel, cloth.vertex_label, cloth.panel_names,
                  cloth.label_names)
    return c, verts[0], verts[1:]


def _pins(cloth: ClothMesh, body_v: np.ndarray, body_f: np.ndarray, cfg: DrapeConfig,
          stitches: np.ndarray | None = None):
    """(pinned vertices (P,), their skin attachment) for `pins.labels` (see `skin_attachment`).
    Stitched vertices (pairs (S, 2)) are anchored where their pair meets (its midpoint), so the
    pins of a seam's two ends do not hold the seam open; a vertex sewn to an edge that is not
    pinned (a dress's skirt waist, sewn to the bodice) is not pinned: the seam, not the skin,
    holds it there."""
    pins = pin_vertices(cloth, cfg.pins.labels)
    if not len(pins):
        return pins, None
    x = cloth.vertices.copy()
    if stitches is not None and len(stitches):
        pinned = np.zeros(cloth.n_vertices, bool)
        pinned[pins] = True
        loose = np.zeros(cloth.n_vertices, bool)
        for a, b in ((0, 1), (1, 0)):
            loose[stitches[pinned[stitches[:, a]] & ~pinned[stitches[:, b]], a]] = True
        pins = pins[~loose[pins]]
        if not len(pins):
            return pins, None
        mid = 0.5 * (x[stitches[:, 0]] + x[stitches[:, 1]])
        x[stitches[:, 0]], x[stitches[:, 1]] = mid, mid
    return pins, skin_attachment(x[pins], body_v, body_f, cfg.cloth.radius + cfg.contact.margin)


def _sew(clothes, stitches, bodies_v, faces, cfg: DrapeConfig, run: RunState, device: str):
    """Phase 2; returns (positions per world (N_w, 3) where its seams closed, PhaseEnd)."""
    from .monitor import Goal
    from .newton_backend import ClothSim, WorldSpec

    specs = [WorldSpec(c, bv, f, s, *_pins(c, bv, f, cfg, s)) for c, s, bv, f in zip(clothes, stitches, bodies_v, faces)]
    sim = ClothSim(specs, cfg.cloth, cfg.contact, cfg.solver, device)  # no self-contact: seams must meet
    sim.set_contact(cfg.contact.ke, cfg.contact.sew_mu)
    sim.set_pins(cfg.pins.ke)
    sim.air_damping = cfg.sew.damping
    start = [np.linalg.norm(c.vertices[s[:, 0]] - c.vertices[s[:, 1]], axis=1) for c, s in zip(clothes, stitches)]
    sim.set_stitches(cfg.sew.spring_ke, cfg.sew.spring_kd, start)
    tol = [cfg.sew.weld_tolerance * np.median(c.rest_edges()[1]) for c in clothes]

    def shrink(frame: int) -> None:  # the rest lengths close linearly over close_frames
        sim.scale_stitch_rest(max(0.0, 1.0 - (frame + 1) / cfg.sew.close_frames))

    goal = Goal(stitches=stitches, tol=tol, close_frames=cfg.sew.close_frames)
    return run_phase(sim, run, "sew", goal, cfg.sew.max_frames, shrink)


def tangled_start_reason(tangle: float, cfg: DrapeConfig) -> str:
    """Why a welded garment that starts tangled fails at once (SewConfig.max_tangle)."""
    return (f"tangled start: {tangle:.3g} intersecting triangle pairs per triangle after sewing (more than "
            f"sew.max_tangle = {cfg.sew.max_tangle:g}; the gate allows 0.03): panels placed through each other "
            f"or seams pulled across the body; check the pattern's placement and stitches (no retry: settling "
            f"cannot undo it)")


def start_tangles(garments: Sequence[ClothMesh]) -> list[float]:
    """Intersecting pairs of non-adjacent triangles per triangle of each welded garment."""
    from .quality import self_intersections

    return [self_intersections(g.vertices, g.faces) / max(len(g.faces), 1) for g in garments]


def _settle(garments, bodies_v, faces, motions, cfg: DrapeConfig, run: RunState, device: str, self_contact: bool):
    """Phase 4 on the welded garments (cloth self-contact if `self_contact`); returns (positions
    per world, PhaseEnd)."""
    from .newton_backend import WorldSpec

    specs = [WorldSpec(g, bv, f, None, *_pins(g, bv, f, cfg)) for g, bv, f in zip(garments, bodies_v, faces)]
    sim = gravity_sim(specs, cfg, device, self_contact, cfg.pins.ke)

    held = [held_stiffness(g, spec.pins, cfg) for g, spec in zip(garments, specs)]

    def release(frame: int) -> None:
        if frame == cfg.pins.release_frame:
            sim.set_pins(held)

    return play_and_settle(sim, run, "settle", motions, cfg.settle, cfg.settle.max_frames,
                           max(cfg.settle.min_frames, cfg.pins.release_frame + 1), release)


def _settle_groups(garments, bodies_v, faces, motions, self_contact: list[bool], cfg: DrapeConfig, run: RunState,
                   device: str):
    """Phase 4 with the worlds grouped by what changes the whole model (self-contact on or off)
    or the phase's schedule (an arm-lowering motion or a static body), one model per group, so
    that a world's drape does not depend on its batch mates. Returns (positions per world,
    PhaseEnd per world)."""
    groups: dict[tuple[bool, bool], list[int]] = {}
    for w, (sc, m) in enumerate(zip(self_contact, motions)):
        groups.setdefault((sc, m is None), []).append(w)
    final: list = [None] * len(garments)
    ends: list = [None] * len(garments)
    for (sc, static), ids in groups.items():
        sub = run.subset(ids)
        g, b, f, m = ([seq[i] for i in ids] for seq in (garments, bodies_v, faces, motions))
        xs, end = _settle(g, b, f, None if static else m, cfg, sub, device, sc)
        run.merge(ids, sub)
        for k, w in enumerate(ids):
            final[w] = xs[k]
            ends[w] = (end.settled[k], end.frames[k], float(end.moving[k]))
    return final, ends


def drape_batch(items: Sequence[DrapeItem], cfg: DrapeConfig = DrapeConfig(), device: str = "cpu",
                progress: Progress | None = None) -> list[DrapeResult]:
    """Drape several garment-body pairs as separate worlds of Newton models (on a GPU they run in
    parallel; on the CPU the same code steps them one after another). Every world's result is the
    one it gets alone: the checks and stopping decisions are per world (`pipeline.sim.monitor`),
    worlds whose garments need other solver settings (`solver_for`: long-hanging ones) drape in a
    model of their own, and worlds that need another settling model (self-contact, a static body)
    settle in their own. Raises ValueError for bad inputs (NaN vertices, stitch index out of
    range, empty meshes); simulation failures are reported in each result."""
    if not len(items):
        raise ValueError("drape_batch needs at least one item")
    for it in items:
        validate_body(it.body.rest_vertices, it.body.faces)
    parsed = [from_box_mesh(it.box) for it in items]
    groups: dict[DrapeConfig, list[int]] = {}
    for k, (cloth, _) in enumerate(parsed):
        groups.setdefault(solver_for(cloth, cfg), []).append(k)
    out: list = [None] * len(items)
    for group_cfg, ids in groups.items():
        for k, res in zip(ids, _drape_group([items[k] for k in ids], [parsed[k] for k in ids], group_cfg, device,
                                            progress)):
            out[k] = res
    return out


def _drape_group(items: Sequence[DrapeItem], parsed, cfg: DrapeConfig, device: str,
                 progress: Progress | None) -> list[DrapeResult]:
    """`drape_batch` of items that share their settings (one model per phase)."""
    starts = [_start(it, c, cfg) for it, (c, _) in zip(items, parsed)]
    clothes, stitches = [s[0] for s in starts], [p[1] for p in parsed]
    faces = [it.body.faces for it in items]
    run = RunState([it.body.rest_vertices for it in items], cfg.guard, progress)
    xs, sewn = _sew(clothes, stitches, [s[1] for s in starts], faces, cfg, run, device)
    garments = [weld(c, s, x) for c, s, x in zip(clothes, stitches, xs)]
    tangles = start_tangles(garments)
    broken = [t > cfg.sew.max_tangle for t in tangles]
    for w, t in enumerate(tangles):
        if run.failure[w] is None and broken[w]:
            run.failure[w] = tangled_start_reason(t, cfg)
    self_contact = [cfg.self_contact.enabled and t <= cfg.self_contact.max_start_tangle for t in tangles]
    final, ends = _settle_groups(garments, [s[1] for s in starts], faces, [s[2] for s in starts], self_contact, cfg,
                                 run, device)
    final, resolved = resolve_batch(garments, final, [it.body.rest_vertices for it in items], faces, cfg,
                                    self_contact, device, skip=[f is not None for f in run.failure])
    seconds = run.elapsed()
    out = []
    for w, (g, x) in enumerate(zip(garments, final)):
        garment = ClothMesh(x, g.faces, g.face_uv, g.face_panel, g.vertex_label, g.panel_names, g.label_names,
                            g.weld_map)
        at, settle_frames, moving = ends[w]
        metrics = {"sew_frames": sewn.frames[w], "seam_gap": float(sewn.gaps[w]), "settle_frames": settle_frames,
                   "settled": at is not None and run.failure[w] is None, "moving_fraction": moving,
                   "seconds": seconds / len(items), "batch_seconds": seconds, "worlds": len(items),
                   "box_vertices": len(parsed[w][0].vertices), "garment_vertices": garment.n_vertices,
                   "device": device, "self_contact": self_contact[w], "substeps": cfg.solver.substeps,
                   "start_tangle": tangles[w],
                   "broken_start": broken[w], "failure": run.failure[w],
                   **resolved[w].metrics()}
        metrics["frames"] = metrics["sew_frames"] + metrics["settle_frames"] + resolved[w].frames
        metrics["drop"] = top_drop(parsed[w][0].vertices, x[g.weld_map])
        out.append(DrapeResult(garment, x[g.weld_map], metrics, run.failure[w]))
    return out


def drape(box, body: SimBody, cfg: DrapeConfig = DrapeConfig(), device: str = "cpu",
          progress: Progress | None = None) -> DrapeResult:
    """Drape one box mesh (pipeline.patterns.BoxMesh) on `body` (SimBody.from_model for the
    arms-raised sewing pose, or SimBody.static(vertices, shell_faces)). See the module doc."""
    return drape_batch([DrapeItem(box, body)], cfg, device, progress)[0]
