"""A garment simulated along a motion clip, frame by frame, with the `pose` stage's simulation.

`play_clip` runs one Newton model (the pose stage's `posing._sim`: the waist's skin attachments,
contact, gravity, tethers for a long garment) through:
  1. the lead-in: the body moves from the canonical pose (where the garment rests) to the clip's
     first frame over the pose stage's motion schedule (`posing._schedule`: `PoseConfig.frames`,
     or more where the skin under the garment would outrun `max_skin_speed`), then settles there
     (`settle_frames` budget, `drape.settle` criterion), as a pose target does; that is frame 0;
  2. the clip itself at its own rate, one simulated frame (`drape.solver.frame_dt`) per clip
     frame, in chunks of `chunk_frames`: each chunk's body frames are evaluated and uploaded at
     once (`ClothSim.load_motions`, with the previous frame first, so the body's surface velocity
     is continuous across chunks) and played by the pose stage's frame loop (`motion.run_phase`:
     the guards against NaN and explosions, per frame).
A clip is real time: it is not slowed down where the skin moves faster than `max_skin_speed`;
each frame's skin speed is reported instead (`ClipChunk.skin_speed`).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .config import PoseConfig
from .garment import ClothMesh
from .motion import SimBody, interpolate_poses, play_and_settle, run_phase, skin_under


@dataclass
class ClipChunk:
    """Consecutive simulated frames `start` .. `start + len(garment) - 1` of a clip: garment
    (K, N, 3) m and body (K, V, 3) m vertices per frame, skin_speed (K,) m/s (the peak speed of
    the skin under the garment into that frame; the lead-in's peak for frame 0), seconds (wall
    time of the simulation of these frames), failure (None, or why the simulation stopped: the
    frames after it are not simulated) and, on frame 0's chunk, `lead_in` (its frames, settled)."""

    start: int
    garment: np.ndarray
    body: np.ndarray
    skin_speed: np.ndarray
    seconds: float
    failure: str | None = None
    lead_in: dict | None = None


def clip_settings(garment: ClothMesh, cfg: PoseConfig, self_contact: bool | None = None) -> PoseConfig:
    """The pose settings this garment is simulated with: at least the substeps a long-hanging
    garment needs (`holds.solver_for`, as its drape had) and, if given, cloth self-contact on/off."""
    from .holds import solver_for

    drape = solver_for(garment, cfg.drape)
    if self_contact is not None:
        drape = dataclasses.replace(drape, self_contact=dataclasses.replace(drape.self_contact, enabled=self_contact))
    return cfg if drape == cfg.drape else dataclasses.replace(cfg, drape=drape)


def _peak_speed(frames: np.ndarray, under: np.ndarray, frame_dt: float) -> np.ndarray:
    """(K - 1,) peak speed m/s of the vertices `under` between consecutive frames (K, V, 3)."""
    return np.linalg.norm(np.diff(frames[:, under], axis=0), axis=2).max(axis=1) / frame_dt


def play_clip(garment: ClothMesh, body: SimBody, thetas: np.ndarray, cfg: PoseConfig = PoseConfig(),
              chunk_frames: int = 60, device: str = "cpu", tether_anchors: np.ndarray | None = None
              ) -> Iterator[ClipChunk]:
    """Simulate `garment` (a ClothMesh at rest on `body`'s canonical pose) while `body` (posable,
    SimBody.from_model) plays `thetas` (T, J, 3) rad, one frame per `cfg.drape.solver.frame_dt`.
    Yields frame 0 (after the lead-in, see the module doc), then chunks of up to `chunk_frames`
    frames, in order; after a simulation failure one last chunk carries it and nothing follows.
    tether_anchors (K,): vertex ids the pose stage's long-range tethers (`tethers.geodesic_tethers`,
    slack `pins.tether_slack`) start from, in place of those `holds.tethers_for` gives (None: those).
    ValueError for bad inputs (raised before anything is simulated)."""
    from .draping import RunState
    from .monitor import Goal
    from .posing import PoseJob, _schedule, _sim, check_job

    _, thetas = check_job(PoseJob(garment, body, list(thetas), cfg))
    if chunk_frames < 1:
        raise ValueError(f"chunk_frames must be >= 1, got {chunk_frames}")
    dt = cfg.drape.solver.frame_dt
    under = skin_under(body, garment.vertices)
    t0 = time.perf_counter()
    n, speed = _schedule(under, body, np.zeros_like(thetas[0]), thetas[0], cfg)
    lead = body.pose(interpolate_poses(np.zeros_like(thetas[0]), thetas[0], n))[0]
    run = RunState([lead.reshape(-1, 3)], cfg.drape.guard)
    sim = _sim([(garment, body)], cfg, device)
    if tether_anchors is not None and len(tether_anchors):
        from .tethers import geodesic_tethers

        sim.set_tethers([geodesic_tethers(garment, tether_anchors, cfg.drape.pins.tether_slack)])
    xs, end = play_and_settle(sim, run, "lead-in", [lead], cfg.drape.settle, n + cfg.settle_frames,
                              n + cfg.min_settle_frames)
    lead_in = {"motion_frames": n, "skin_speed": speed, "frames": end.frames[0],
               "settled": end.settled[0] is not None and run.failure[0] is None}
    yield ClipChunk(0, xs[0][None], lead[-1:], np.array([speed]), time.perf_counter() - t0, run.failure[0], lead_in)
    if run.failure[0] is not None:
        return
    for a in range(1, len(thetas), chunk_frames):
        b = min(a + chunk_frames, len(thetas))
        t0 = time.perf_counter()
        frames = body.pose(thetas[a - 1:b])[0]  # the previous frame first: the velocity into frame a
        sim.load_motions([frames])
        run.bounds = [(frames.reshape(-1, 3).min(0), frames.reshape(-1, 3).max(0))]
        captured: list[np.ndarray] = []

        def before(frame: int) -> None:
            if frame:  # the cloth at the end of the previous frame
                captured.append(sim.positions()[0])
            sim.body_frame(frame + 1)

        xs, _ = run_phase(sim, run, f"clip frames {a}-{b - 1}", Goal(min_frames=b - a), b - a, before)
        captured.append(xs[0])
        k = len(captured)
        yield ClipChunk(a, np.stack(captured), frames[1:k + 1], _peak_speed(frames[:k + 1], under, dt),
                        time.perf_counter() - t0, run.failure[0])
        if run.failure[0] is not None:
            return
