"""Collision resolution before the gate: cloth vertices that ended inside the body are drawn out
along the body normal to the cloth's contact offset by springs while the garment settles a few
frames with contact (and self-contact, where the world had it) on, so the push is taken up by the
cloth around it (a pushed vertex alone would leave a spike) and the layers outside it move with it.
Moving the vertices there at once made a fold jump through the layer above it: on a T-shirt with
raised arms the pass turned 0.05 self-intersecting pairs per triangle into 0.28. Runs after
draping and after posing; the gate is unchanged (no vertex inside).

Why it is needed: the frame loop resolves contact per particle with penalty springs, and where
two layers of cloth are pressed together by self-contact, or a fold is pinched in a body crease
(armpit, hip when sitting), a few vertices end a few millimetres inside the skin although the
drape is right everywhere else (measured: 1-21 vertices, up to 19 mm, in sit and arms-up poses).

Counted and recorded per world (`ResolveReport`): how many vertices were inside before the pass
and how deep, the rounds and frames it took, and how many were left inside after the last settle
(those get a last push without settling, also counted). A vertex inside two overlapping parts of
the posed body (winding number above 1.5: an LBS thigh sunk into the belly) has no outside
position nearby and is left alone, as the gate leaves it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .config import DrapeConfig
from .garment import ClothMesh


@dataclass
class ResolveReport:
    """One world's collision-resolution work: `inside` vertices inside the body before the pass and
    their `max_depth` (m); `rounds` push-and-settle rounds and `frames` simulated in all; `final_push`
    vertices still inside after the last round, pushed out without settling; `left_inside` of those
    still inside after that push (no outside position found near them: the gate will count them)."""

    inside: int = 0
    max_depth: float = 0.0
    rounds: int = 0
    frames: int = 0
    final_push: int = 0
    left_inside: int = 0

    def metrics(self) -> dict:
        return {"resolve_inside": self.inside, "resolve_max_depth": self.max_depth, "resolve_rounds": self.rounds,
                "resolve_frames": self.frames, "resolve_final_push": self.final_push,
                "resolve_left_inside": self.left_inside}


def inside_body(x: np.ndarray, body_v: np.ndarray, body_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ids (K,), depths (K,) m) of points x (N, 3) inside the closed skin: the gate's own test
    (`quality.inside_points`)."""
    from .quality import inside_points

    return inside_points(body_v, body_f, x)[:2]


#: Offsets (times the cloth's) of the pushes tried in turn on a vertex that the last push left inside.
RETRY_OFFSETS = (1.0, 0.5, 0.25)


def push_offset(cfg: DrapeConfig) -> float:
    """How far outside the skin (m) a vertex found inside is put: `ResolveConfig.offset`, or the
    cloth's contact distance (radius + margin) when that is unset."""
    return cfg.cloth.radius + cfg.contact.margin if cfg.resolve.offset is None else cfg.resolve.offset


def push_out(x: np.ndarray, ids: np.ndarray, body_v: np.ndarray, body_f: np.ndarray, offset: float) -> np.ndarray:
    """Points x (N, 3) with rows `ids` moved to their closest skin point plus `offset` (m) along
    that face's outward normal (corners counter-clockwise from outside); the rest unchanged.

    In a crease (the armpit, the hip when sitting) that point can lie inside the part across the
    crease: a row still inside is pushed again from where it landed (out of that part), with the
    offsets RETRY_OFFSETS x `offset` in turn (a crease narrower than the offset has room only
    nearer the skin); a row inside after those stays where the last push put it."""
    return _push_out(x, ids, body_v, body_f, offset)[0]


def _push_out(x, ids, body_v, body_f, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """`push_out`, and the rows (K,) still inside after its last push."""
    import igl

    from .newton_backend import unit_normals  # numpy only

    out = np.array(x, np.float64)
    bv, bf = np.asarray(body_v, np.float64), np.asarray(body_f, np.int64)
    todo = np.asarray(ids, np.int64)
    for scale in (1.0,) + RETRY_OFFSETS:
        if not len(todo):
            break
        _, face, closest = igl.signed_distance(out[todo], bv, bf, sign_type=igl.SIGNED_DISTANCE_TYPE_UNSIGNED)[:3]
        out[todo] = closest + scale * offset * unit_normals(bv[bf[face]])
        todo = todo[inside_body(out[todo], bv, bf)[0]]
    return out, todo


def _settle_frames(garments: Sequence[ClothMesh], xs: Sequence[np.ndarray], bodies_v, bodies_f, cfg: DrapeConfig,
                   self_contact: bool, device: str,
                   pulls: Sequence[tuple[np.ndarray, np.ndarray]] | None = None) -> list[np.ndarray]:
    """The garments (at positions xs[w]) after `cfg.resolve.frames` frames at rest on their static
    bodies, contact, gravity and the waist's hold on; one model for the group. `pulls[w]` = (ids
    (K,), targets (K, 3)): those vertices are drawn to their targets outside the body by springs
    of `resolve.pull_ke` (anchored on the skin) instead of being moved there at once, so cloth
    self-contact carries the layers outside them along rather than letting them jump through."""
    from .holds import gravity_sim, pin_vertices, skin_attachment
    from .newton_backend import WorldSpec

    specs, stiffness = [], []
    for w, (g, x, bv, bf) in enumerate(zip(garments, xs, bodies_v, bodies_f)):
        cloth = ClothMesh(x, g.faces, g.face_uv, g.face_panel, g.vertex_label, g.panel_names, g.label_names,
                          g.weld_map)
        held = pin_vertices(g, cfg.pins.hold_labels)
        ids, targets = pulls[w] if pulls is not None else (np.zeros(0, np.int64), np.zeros((0, 3)))
        keep = ~np.isin(held, ids)  # a held vertex that is inside is pulled out, not held in
        pins = np.concatenate([held[keep], ids]).astype(np.int64)
        points = np.concatenate([x[held[keep]], targets])
        skin = skin_attachment(points, bv, bf) if len(pins) else None
        specs.append(WorldSpec(cloth, bv, bf, None, pins, skin))
        stiffness.append(np.concatenate([np.full(int(keep.sum()), cfg.pins.hold_ke),
                                         np.full(len(ids), cfg.resolve.pull_ke)]))
    sim = gravity_sim(specs, cfg, device, self_contact, stiffness)
    for _ in range(cfg.resolve.frames):
        sim.step_frame()
    return sim.positions()


def resolve_batch(garments: Sequence[ClothMesh], xs: Sequence[np.ndarray], bodies_v: Sequence[np.ndarray],
                  bodies_f: Sequence[np.ndarray], cfg: DrapeConfig, self_contact: Sequence[bool],
                  device: str = "cpu", skip: Sequence[bool] | None = None) -> tuple[list[np.ndarray], list[ResolveReport]]:
    """Resolve every world w: garment topology garments[w] at positions xs[w] (N_w, 3) on the
    static body bodies_v[w] (V, 3) / bodies_f[w]; `self_contact[w]` as the world was simulated;
    `skip[w]` worlds (failed ones) are returned as they are. Worlds that need a round settle
    together, one model per self-contact setting (a world's result does not depend on its batch
    mates). Returns (positions per world, ResolveReport per world)."""
    r = cfg.resolve
    offset = push_offset(cfg)
    out = [np.array(x, np.float64) for x in xs]
    reports = [ResolveReport() for _ in xs]
    skip = skip or [False] * len(xs)
    live = [w for w in range(len(xs)) if not skip[w]] if r.enabled else []
    pulls: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for round_ in range(r.rounds + 1):
        todo = []
        for w in live:
            ids, depth = inside_body(out[w], bodies_v[w], bodies_f[w])
            if round_ == 0:
                reports[w].inside, reports[w].max_depth = int(len(ids)), float(depth.max(initial=0.0))
            if not len(ids):
                continue
            pushed, left = _push_out(out[w], ids, bodies_v[w], bodies_f[w], offset)
            if round_ == r.rounds:  # the last check: push without settling
                out[w] = pushed
                reports[w].final_push, reports[w].left_inside = int(len(ids)), int(len(left))
            else:
                pulls[w] = (ids, pushed[ids])
                todo.append(w)
        if not todo:
            break
        for sc in sorted({bool(self_contact[w]) for w in todo}):
            group = [w for w in todo if bool(self_contact[w]) == sc]
            settled = _settle_frames([garments[w] for w in group], [out[w] for w in group],
                                     [bodies_v[w] for w in group], [bodies_f[w] for w in group], cfg, sc, device,
                                     [pulls[w] for w in group])
            for w, x in zip(group, settled):
                if np.isfinite(x).all():
                    out[w] = x
                else:  # a round that blew up keeps the pushed positions (the gate judges)
                    ids, targets = pulls[w]
                    out[w][ids] = targets
                reports[w].rounds += 1
                reports[w].frames += r.frames
        live = todo
    return out, reports
