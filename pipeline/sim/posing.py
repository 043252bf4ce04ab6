"""Posing a draped garment: the body moves from the canonical pose to each target pose (per-joint
quaternion slerp over `PoseConfig.frames` frames, the body model evaluated at every frame and the
collider mesh refitted), the cloth follows physically, then settles at the target.

A motion lasts `PoseConfig.frames` frames, or more where the skin under the garment would move
faster than `PoseConfig.max_skin_speed` (cloth self-contact keeps folds apart only up to a speed:
raised arms in 40 frames tangled a T-shirt), up to `max_motion_frames`; each pose's metrics
record its `motion_frames` and peak `skin_speed`.

Two modes (`PoseConfig.from_canonical`):
  True  (default) every target starts from the canonical drape. The targets are independent, so
        they run as separate worlds of one Newton model (in parallel on a GPU) and a result does
        not depend on which other poses were asked for.
  False the targets are visited in order, each starting from the previous settled pose (one
        world; cheaper per pose for small motions, but every result depends on the path).
Each settled pose then runs the collision-resolution pass (`pipeline.sim.resolve`, the drape's
`resolve` settings) on its posed body before the gate.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .config import PoseConfig, QualityThresholds, with_self_contact
from .draping import Progress, RunState
from .holds import gravity_sim, pin_vertices, skin_attachment
from .garment import ClothMesh, validate_cloth
from .motion import SimBody, interpolate_poses, motion_frames, play_and_settle, skin_under
from .quality import judge_pose
from .resolve import ResolveReport, resolve_batch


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


@dataclass(frozen=True)
class PoseJob:
    """One draped garment to pose: the welded `garment` on `body`'s canonical pose, `targets`
    {name: theta (J, 3)} or a sequence of thetas, and its settings."""

    garment: ClothMesh
    body: SimBody
    targets: Mapping[str, np.ndarray] | Sequence[np.ndarray]
    cfg: PoseConfig = PoseConfig()


def _sim(worlds: Sequence[tuple[ClothMesh, SimBody]], cfg: PoseConfig, device: str):
    """One model of worlds (garment, body) (several worlds may share a garment)."""
    from .newton_backend import WorldSpec

    d = cfg.drape
    specs, attachments = [], {}
    for garment, body in worlds:
        # The waistband's attachment (PinConfig.hold_labels) goes on posing: anchored where the band
        # was draped, riding on the skin as the body moves.
        key = (id(garment), id(body))
        if key not in attachments:
            pins = pin_vertices(garment, d.pins.hold_labels)
            attachments[key] = pins, (skin_attachment(garment.vertices[pins], body.rest_vertices, body.faces)
                                      if len(pins) else None)
        specs.append(WorldSpec(garment, body.rest_vertices, body.faces, None, *attachments[key]))
    return gravity_sim(specs, d, device, d.self_contact.enabled, d.pins.hold_ke)


def _frame(name, theta, x, body_v, end, w, run: RunState, seconds: float, resolved: ResolveReport) -> PoseFrame:
    at = end.settled[w]
    metrics = {"frames": end.frames[w] + resolved.frames, "settled": at is not None and run.failure[w] is None,
               "moving_fraction": float(end.moving[w]), "seconds": seconds, "failure": run.failure[w],
               **resolved.metrics()}
    return PoseFrame(name, theta, x, body_v, metrics, run.failure[w])


def _resolve(garments, xs, bodies, bodies_v, cfg: PoseConfig, run: RunState, device):
    """The collision-resolution pass (`pipeline.sim.resolve`) of each world at its target pose
    (bodies_v[w] (V, 3), the posed skin); failed worlds are kept as they are."""
    sc = cfg.drape.self_contact.enabled
    return resolve_batch(garments, xs, bodies_v, [b.faces for b in bodies], cfg.drape, [sc] * len(xs), device,
                         skip=[f is not None for f in run.failure])


def _schedule(under: np.ndarray, body: SimBody, theta0: np.ndarray, theta1: np.ndarray,
              cfg: PoseConfig) -> tuple[int, float]:
    """(motion frames, peak skin speed m/s) of the motion theta0 -> theta1 of the skin `under` a
    garment (`motion.skin_under`, found once per garment; `motion.motion_frames` with the pose
    settings)."""
    return motion_frames(body, under, theta0, theta1, cfg.frames, cfg.max_skin_speed, cfg.max_motion_frames,
                         cfg.drape.solver.frame_dt)


def _parallel(jobs: Sequence[tuple[ClothMesh, SimBody, list[str], np.ndarray]], cfg: PoseConfig, device,
              progress, speeds: Sequence[float] | None = None) -> list[list[PoseFrame]]:
    """Every target of every job (garment, body, names, thetas (K, J, 3)) as one world of one model,
    each motion over exactly `cfg.frames` frames (`speeds`: their peak skin speeds, for the metrics)."""
    worlds = [(g, b, n, t) for g, b, names, thetas in jobs for n, t in zip(names, thetas)]
    motions = [b.pose(interpolate_poses(np.zeros_like(t), t, cfg.frames))[0] for _, b, _, t in worlds]
    run = RunState([m.reshape(-1, 3) for m in motions], cfg.drape.guard, progress)
    sim = _sim([(g, b) for g, b, _, _ in worlds], cfg, device)
    xs, end = play_and_settle(sim, run, "pose", motions, cfg.drape.settle, cfg.frames + cfg.settle_frames,
                              cfg.frames + cfg.min_settle_frames)
    xs, resolved = _resolve([g for g, *_ in worlds], xs, [b for _, b, *_ in worlds], [m[-1] for m in motions], cfg,
                            run, device)
    seconds = run.elapsed() / len(worlds)
    frames = [_frame(n, t, x, m[-1], end, w, run, seconds, resolved[w])
              for w, ((_, _, n, t), x, m) in enumerate(zip(worlds, xs, motions))]
    for w, f in enumerate(frames):
        f.metrics["motion_frames"] = cfg.frames
        if speeds is not None:
            f.metrics["skin_speed"] = speeds[w]
    out, at = [], 0
    for _, _, names, _ in jobs:
        out.append(frames[at:at + len(names)])
        at += len(names)
    return out


def _chain(garment, body, names, thetas, cfg: PoseConfig, device, progress) -> list[PoseFrame]:
    paths, schedule, prev = [], [], np.zeros_like(thetas[0])
    under = skin_under(body, garment.vertices)
    for t in thetas:
        n, speed = _schedule(under, body, prev, t, cfg)
        paths.append(body.pose(interpolate_poses(prev, t, n))[0])
        schedule.append((n, speed))
        prev = t
    run = RunState([np.concatenate(paths).reshape(-1, 3)], cfg.drape.guard, progress)
    sim = _sim([(garment, body)], cfg, device)
    out = []
    for name, theta, motion, (n, speed) in zip(names, thetas, paths, schedule):
        t0 = run.elapsed()
        xs, end = play_and_settle(sim, run, f"pose {name}", [motion], cfg.drape.settle,
                                  n + cfg.settle_frames, n + cfg.min_settle_frames)
        # the reported pose is resolved; the chain goes on from the simulated state
        xs, resolved = _resolve([garment], xs, [body], [motion[-1]], cfg, run, device)
        out.append(_frame(name, theta, xs[0], motion[-1], end, 0, run, run.elapsed() - t0, resolved[0]))
        out[-1].metrics.update(motion_frames=n, skin_speed=speed)
        if run.failure[0] is not None:
            break  # later poses would start from a broken state
    return out


def check_job(job: PoseJob) -> tuple[list[str], np.ndarray]:
    """(target names, thetas (K, J, 3)) of a job; ValueError for a static body, a bad garment or bad targets."""
    if not job.body.posable:
        raise ValueError("posing needs a posable body (SimBody.from_model)")
    validate_cloth(job.garment)
    names, thetas = _targets(job.targets)
    if thetas.shape[1] != job.body.skin_weights.shape[1]:
        raise ValueError(f"target poses have {thetas.shape[1]} joints, the body {job.body.skin_weights.shape[1]}")
    return names, thetas


def pose_batch(jobs: Sequence[PoseJob], device: str = "cpu", progress: Progress | None = None) -> list[list[PoseFrame]]:
    """Pose several garments: per job one PoseFrame per target, in order (in the chained mode a
    failure ends its list early). Jobs with the same settings run as the worlds of one model
    (every target a world; in parallel on a GPU); a world's result does not depend on the others.
    ValueError for bad inputs (raised before anything is simulated)."""
    parsed = [check_job(j) for j in jobs]
    out: list = [None] * len(jobs)
    # Targets run as worlds of one model per (settings, motion frames): every world of a model
    # plays the same number of motion frames, and a slow motion (raised arms) must not slow the
    # others down (`_schedule`).
    groups: dict[PoseConfig, list[tuple[int, list[int], list[float]]]] = {}
    for k, job in enumerate(jobs):
        if not job.cfg.from_canonical:
            out[k] = _chain(job.garment, job.body, *parsed[k], job.cfg, device, progress)
            continue
        names, thetas = parsed[k]
        out[k] = [None] * len(names)
        plan: dict[int, tuple[list[int], list[float]]] = {}
        under = skin_under(job.body, job.garment.vertices)
        for i, t in enumerate(thetas):
            n, speed = _schedule(under, job.body, np.zeros_like(t), t, job.cfg)
            plan.setdefault(n, ([], []))
            plan[n][0].append(i)
            plan[n][1].append(speed)
        for n, (ids, speeds) in sorted(plan.items()):
            groups.setdefault(dataclasses.replace(job.cfg, frames=n), []).append((k, ids, speeds))
    for cfg, parts in groups.items():
        batch = [(jobs[k].garment, jobs[k].body, [parsed[k][0][i] for i in ids], parsed[k][1][ids])
                 for k, ids, _ in parts]
        speeds = [v for _, _, sp in parts for v in sp]
        for (k, ids, _), frames in zip(parts, _parallel(batch, cfg, device, progress, speeds)):
            for i, f in zip(ids, frames):
                out[k][i] = f
    return out


def pose_garment(garment: ClothMesh, body: SimBody, targets: Mapping[str, np.ndarray] | Sequence[np.ndarray],
                 cfg: PoseConfig = PoseConfig(), device: str = "cpu",
                 progress: Progress | None = None) -> list[PoseFrame]:
    """The draped `garment` (a welded ClothMesh on body's canonical pose, e.g. DrapeResult.garment)
    at each target pose: {name: theta (J, 3)} or a sequence of thetas (radians, POSE_JOINTS
    order). `body` must be posable (SimBody.from_model). Returns one PoseFrame per target, in
    order (in the chained mode a failure ends the list early). ValueError for bad inputs."""
    return pose_batch([PoseJob(garment, body, targets, cfg)], device, progress)[0]


def _pose_retry(entry: dict, cfg, t: QualityThresholds):
    """The PoseConfig to pose a failed pose with once more, or None: cloth self-contact where its
    folds passed through each other (and it was off), 1.5x the settling budget where it did not
    settle; other failures (penetration, stretch, explosions) are not retried: self-contact does not
    cure them (measured on sit: cloth held between folds is pressed into the hip crease)."""
    q = entry.get("quality") or {}
    if q.get("self_intersection_ratio", 0.0) > t.max_self_intersection_ratio and not cfg.drape.self_contact.enabled:
        return dataclasses.replace(cfg, drape=with_self_contact(cfg.drape))
    if q and t.require_settled and not entry["metrics"].get("settled", True):
        return dataclasses.replace(cfg, settle_frames=int(cfg.settle_frames * 1.5))
    return None


def pose_and_judge_batch(jobs: Sequence[PoseJob], body_faces: Sequence[np.ndarray],
                         t: QualityThresholds = QualityThresholds(), device: str = "cpu", progress=None):
    """Pose every job (`pose_batch`) and judge each pose (`judge_pose`, body faces body_faces[k]).
    A failed pose is posed once more with the settings `_pose_retry` picks for its failure
    (self-contact for interpenetrating folds, a longer settling budget for an unsettled one), so
    only those pay for them; the retries of all jobs run as one more batch per setting. Returns
    per job (frames, entries): the kept PoseFrame per pose, in order, and per pose its entry with
    "self_contact" (the setting that produced it) and, for a retried pose, "first_reason"."""
    results = []
    for job, frames, faces in zip(jobs, pose_batch(jobs, device, progress), body_faces):
        entries = {f.name: {**judge_pose(job.garment, f, faces, t), "self_contact": job.cfg.drape.self_contact.enabled}
                   for f in frames}
        results.append(({f.name: f for f in frames}, entries))
    again_jobs, owners = [], []
    for k, (job, (_, entries)) in enumerate(zip(jobs, results)):
        retries: dict = {}
        for name, e in entries.items():
            if not e["ok"] and (again := _pose_retry(e, job.cfg, t)) is not None:
                retries.setdefault(again, []).append(name)
        targets = job.targets if isinstance(job.targets, Mapping) else dict(zip(_targets(job.targets)[0], job.targets))
        for again, names in retries.items():
            again_jobs.append(PoseJob(job.garment, job.body, {n: targets[n] for n in names}, again))
            owners.append(k)
    for k, job, frames in zip(owners, again_jobs, pose_batch(again_jobs, device, progress)):
        by_name, entries = results[k]
        for f in frames:
            first = entries[f.name]["reason"]
            entries[f.name] = {**judge_pose(job.garment, f, body_faces[k], t),
                               "self_contact": job.cfg.drape.self_contact.enabled, "first_reason": first}
            by_name[f.name] = f
    return [(list(by_name.values()), entries) for by_name, entries in results]


def pose_and_judge(garment: ClothMesh, body, targets: dict, cfg, body_f: np.ndarray,
                   t: QualityThresholds = QualityThresholds(), device: str = "cpu", progress=None):
    """`pose_and_judge_batch` of one garment: (frames, entries)."""
    return pose_and_judge_batch([PoseJob(garment, body, targets, cfg)], [body_f], t, device, progress)[0]
