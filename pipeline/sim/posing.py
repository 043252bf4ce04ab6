"""Posing a draped garment: the body moves from the canonical pose to each target pose (per-joint
quaternion slerp over `PoseConfig.frames` frames, the body model evaluated at every frame and the
collider mesh refitted), the cloth follows physically, then settles at the target.

Two modes (`PoseConfig.from_canonical`):
  True  (default) every target starts from the canonical drape. The targets are independent, so
        they run as separate worlds of one Newton model (in parallel on a GPU) and a result does
        not depend on which other poses were asked for.
  False the targets are visited in order, each starting from the previous settled pose (one
        world; cheaper per pose for small motions, but every result depends on the path).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .config import PoseConfig, QualityThresholds, with_self_contact
from .draping import Progress, RunState, pin_vertices, skin_attachment
from .garment import ClothMesh, validate_cloth
from .motion import SimBody, interpolate_poses, play_and_settle
from .quality import judge_pose


@dataclass
class PoseFrame:
    """The garment at one target pose: name, theta (J, 3) axis-angle, garment_vertices (M, 3) m
    (same faces and weld map as the draped garment), body_vertices (V, 3) m (the posed body),
    metrics (frames, settled, seconds) and failure (None, or why the simulation stopped)."""

    name: str
    theta: np.ndarray
    garment_vertices: np.ndarray
    body_vertices: np.ndarray
    metrics: dict = field(default_factory=dict)
    failure: str | None = None


def _targets(targets) -> tuple[list[str], np.ndarray]:
    """(names, thetas (K, J, 3)) from {name: theta}, a (K, J, 3) array or a list of (J, 3)."""
    if isinstance(targets, Mapping):
        names, thetas = list(targets), [np.asarray(t, np.float64) for t in targets.values()]
    else:
        thetas = [np.asarray(t, np.float64) for t in targets]
        names = [f"pose{k:02d}" for k in range(len(thetas))]
    if not thetas:
        raise ValueError("pose_garment needs at least one target pose")
    stack = np.stack(thetas)
    if stack.ndim != 3 or stack.shape[2] != 3 or not np.isfinite(stack).all():
        raise ValueError(f"target poses must be finite (K, J, 3) axis-angles, got shape {stack.shape}")
    return names, stack


def _sim(garment: ClothMesh, body: SimBody, n_worlds: int, cfg: PoseConfig, device: str):
    from .newton_backend import ClothSim, WorldSpec

    d = cfg.drape
    # The waistband's attachment (PinConfig.hold_labels) goes on posing: anchored where the band
    # was draped, riding on the skin as the body moves.
    pins = pin_vertices(garment, d.pins.hold_labels)
    skin = skin_attachment(garment.vertices[pins], body.rest_vertices, body.faces) if len(pins) else None
    sim = ClothSim([WorldSpec(garment, body.rest_vertices, body.faces, None, pins, skin) for _ in range(n_worlds)],
                   d.cloth, d.contact, d.solver, device, d.self_contact)
    sim.set_contact(d.contact.ke, d.contact.mu)
    sim.set_pins(d.pins.hold_ke)
    sim.set_gravity(d.solver.gravity)
    sim.air_damping = d.solver.air_damping
    return sim


def _frame(name, theta, x, body_v, settling, w, frames, run: RunState, seconds: float) -> PoseFrame:
    at = settling.settled[w]
    metrics = {"frames": (at + 1) if at is not None else frames, "settled": at is not None and run.failure[w] is None,
               "moving_fraction": float(settling.moving[w]), "seconds": seconds, "failure": run.failure[w]}
    return PoseFrame(name, theta, x, body_v, metrics, run.failure[w])


def _parallel(garment, body, names, thetas, cfg: PoseConfig, device, progress) -> list[PoseFrame]:
    canonical = np.zeros_like(thetas[0])
    motions = [body.pose(interpolate_poses(canonical, t, cfg.frames))[0] for t in thetas]
    run = RunState([m.reshape(-1, 3) for m in motions], cfg.drape.guard, progress)
    sim = _sim(garment, body, len(thetas), cfg, device)
    xs, settling = play_and_settle(sim, run, "pose", motions, cfg.drape.settle, cfg.frames + cfg.settle_frames,
                                   cfg.frames + cfg.min_settle_frames)
    seconds = run.elapsed() / len(thetas)
    return [_frame(n, t, x, m[-1], settling, w, settling.frames, run, seconds)
            for w, (n, t, x, m) in enumerate(zip(names, thetas, xs, motions))]


def _chain(garment, body, names, thetas, cfg: PoseConfig, device, progress) -> list[PoseFrame]:
    paths, prev = [], np.zeros_like(thetas[0])
    for t in thetas:
        paths.append(body.pose(interpolate_poses(prev, t, cfg.frames))[0])
        prev = t
    run = RunState([np.concatenate(paths).reshape(-1, 3)], cfg.drape.guard, progress)
    sim = _sim(garment, body, 1, cfg, device)
    out = []
    for name, theta, motion in zip(names, thetas, paths):
        t0 = run.elapsed()
        xs, settling = play_and_settle(sim, run, f"pose {name}", [motion], cfg.drape.settle,
                                       cfg.frames + cfg.settle_frames, cfg.frames + cfg.min_settle_frames)
        out.append(_frame(name, theta, xs[0], motion[-1], settling, 0, settling.frames, run, run.elapsed() - t0))
        if run.failure[0] is not None:
            break  # later poses would start from a broken state
    return out


def pose_garment(garment: ClothMesh, body: SimBody, targets: Mapping[str, np.ndarray] | Sequence[np.ndarray],
                 cfg: PoseConfig = PoseConfig(), device: str = "cpu",
                 progress: Progress | None = None) -> list[PoseFrame]:
    """The draped `garment` (a welded ClothMesh on body's canonical pose, e.g. DrapeResult.garment)
    at each target pose: {name: theta (J, 3)} or a sequence of thetas (radians, POSE_JOINTS
    order). `body` must be posable (SimBody.from_model). Returns one PoseFrame per target, in
    order (in the chained mode a failure ends the list early). ValueError for bad inputs."""
    if not body.posable:
        raise ValueError("posing needs a posable body (SimBody.from_model)")
    validate_cloth(garment)
    names, thetas = _targets(targets)
    if thetas.shape[1] != body.skin_weights.shape[1]:
        raise ValueError(f"target poses have {thetas.shape[1]} joints, the body {body.skin_weights.shape[1]}")
    run = _parallel if cfg.from_canonical else _chain
    return run(garment, body, names, thetas, cfg, device, progress)


def _pose_retry(entry: dict, cfg, t: QualityThresholds):
    """The PoseConfig to pose a failed pose with once more, or None: cloth self-contact where its
    folds passed through each other (and it was off), 1.5x the settling budget where it did not
    settle; other failures (penetration, stretch, explosions) are not retried: self-contact does not
    cure them (measured on sit: cloth held between folds is pressed into the hip crease)."""
    import dataclasses

    q = entry.get("quality") or {}
    if q.get("self_intersection_ratio", 0.0) > t.max_self_intersection_ratio and not cfg.drape.self_contact.enabled:
        return dataclasses.replace(cfg, drape=with_self_contact(cfg.drape))
    if q and t.require_settled and not entry["metrics"].get("settled", True):
        return dataclasses.replace(cfg, settle_frames=int(cfg.settle_frames * 1.5))
    return None


def pose_and_judge(garment: ClothMesh, body, targets: dict, cfg, body_f: np.ndarray,
                   t: QualityThresholds = QualityThresholds(), device: str = "cpu", progress=None):
    """Pose `garment` on `body` at `targets` {name: theta (J, 3)} (`pose_garment` with PoseConfig
    `cfg`) and judge each pose (`judge_pose`, body faces body_f). A failed pose is posed once more
    with the settings `_pose_retry` picks for its failure (self-contact for interpenetrating
    folds, a longer settling budget for an unsettled one), so only those pay for them. Returns
    (frames, entries): the kept PoseFrame per pose, in order, and per pose its entry with
    "self_contact" (the setting that produced it) and, for a retried pose, "first_reason"."""
    frames = pose_garment(garment, body, targets, cfg, device, progress)
    entries = {f.name: {**judge_pose(garment, f, body_f, t), "self_contact": cfg.drape.self_contact.enabled}
               for f in frames}
    by_name = {f.name: f for f in frames}
    retries: dict = {}
    for name, e in entries.items():
        if not e["ok"] and (again := _pose_retry(e, cfg, t)) is not None:
            retries.setdefault(again, []).append(name)
    for again, names in retries.items():
        for f in pose_garment(garment, body, {n: targets[n] for n in names}, again, device, progress):
            first = entries[f.name]["reason"]
            entries[f.name] = {**judge_pose(garment, f, body_f, t), "self_contact": again.drape.self_contact.enabled,
                               "first_reason": first}
            by_name[f.name] = f
    return [by_name[n] for n in by_name], entries
