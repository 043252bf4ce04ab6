"""Per-world checks of a running `ClothSim`, computed on its device after every frame: the guards
(NaN, speed, extent), settling (moving fraction, quiet frames) and, while sewing, the largest seam
gap. A world *finishes* at its first guard failure or when its phase's goal is met (settled; seams
closed), and its cloth positions are frozen into a snapshot at that frame; its particles are then
made inactive (the solver skips them) while the model steps the others.

Why on the device: a GPU run that copied every world's positions to the host after every frame
spent its time in copies and synchronisation. Here the host reads a few (W,) arrays every
`motion.POLL_EVERY` frames (to stop when every world has finished) and the snapshot once at the end.
Each decision is taken per world and per frame on the device, with the former host checks'
semantics (float64 arithmetic on the float32 state), so a world's result depends neither on
the polling rate nor on the other worlds of its batch.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .config import GuardConfig, SettleConfig

NAN, SPEED, EXTENT = 1, 2, 3  # failure codes, see `Monitor.failure`


def _kernels():
    """The monitor's warp kernels, compiled once."""
    if hasattr(_kernels, "k"):
        return _kernels.k
    from .newton_backend import _warp

    wp = _warp()

    @wp.func
    def as_f64(v: wp.vec3):
        return wp.vec3d(wp.float64(v[0]), wp.float64(v[1]), wp.float64(v[2]))

    @wp.func
    def norm64(d: wp.vec3d):
        return wp.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])

    @wp.kernel
    def cloth_stats(q: wp.array(dtype=wp.vec3), qd: wp.array(dtype=wp.vec3), prev: wp.array(dtype=wp.vec3),
                    particle: wp.array(dtype=wp.int32), world: wp.array(dtype=wp.int32),
                    lo: wp.array(dtype=wp.vec3d), hi: wp.array(dtype=wp.vec3d), moving_speed: wp.float64,
                    bad: wp.array(dtype=wp.int32), speed: wp.array(dtype=wp.float64),
                    out: wp.array(dtype=wp.float64), moving: wp.array(dtype=wp.int32)):
        i = wp.tid()
        p = particle[i]
        w = world[i]
        x = as_f64(q[p])
        v = as_f64(qd[p])
        finite = wp.isfinite(x[0]) and wp.isfinite(x[1]) and wp.isfinite(x[2])
        finite = finite and wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])
        if not finite:
            wp.atomic_add(bad, w, 1)
            return
        wp.atomic_max(speed, w, norm64(v))
        a = lo[w] - x
        b = x - hi[w]
        wp.atomic_max(out, w, wp.max(wp.max(wp.max(a[0], a[1]), wp.max(a[2], b[0])), wp.max(b[1], b[2])))
        if norm64(x - as_f64(prev[p])) > moving_speed:
            wp.atomic_add(moving, w, 1)

    @wp.kernel
    def seam_gaps(q: wp.array(dtype=wp.vec3), a: wp.array(dtype=wp.int32), b: wp.array(dtype=wp.int32),
                  world: wp.array(dtype=wp.int32), gap: wp.array(dtype=wp.float64)):
        s = wp.tid()
        d = as_f64(q[a[s]]) - as_f64(q[b[s]])
        g = norm64(d)
        if wp.isfinite(g):
            wp.atomic_max(gap, world[s], g)

    @wp.kernel
    def update_worlds(frame: int, has_prev: int, settle: int, min_frames: int, window: int,
                      moving_fraction: wp.float64, sew: int, close_frames: int, max_speed: wp.float64,
                      max_extent: wp.float64, n_cloth: wp.array(dtype=wp.int32), tol: wp.array(dtype=wp.float64),
                      bad: wp.array(dtype=wp.int32), speed: wp.array(dtype=wp.float64),
                      out: wp.array(dtype=wp.float64), moving: wp.array(dtype=wp.int32),
                      gap: wp.array(dtype=wp.float64),
                      fail_frame: wp.array(dtype=wp.int32), fail_code: wp.array(dtype=wp.int32),
                      fail_value: wp.array(dtype=wp.float64), quiet: wp.array(dtype=wp.int32),
                      moving_at: wp.array(dtype=wp.float64), gap_at: wp.array(dtype=wp.float64),
                      done: wp.array(dtype=wp.int32), goal: wp.array(dtype=wp.int32)):
        w = wp.tid()
        if done[w] != -1:
            return
        if bad[w] > 0:
            fail_code[w] = 1
        elif speed[w] > max_speed:
            fail_code[w] = 2
            fail_value[w] = speed[w]
        elif out[w] > max_extent:
            fail_code[w] = 3
            fail_value[w] = out[w]
        if fail_code[w] != 0:
            fail_frame[w] = frame
            done[w] = frame
            return
        if settle != 0 and has_prev != 0:
            frac = wp.float64(moving[w]) / wp.float64(n_cloth[w])
            moving_at[w] = frac
            if frame >= min_frames and frac < moving_fraction:
                quiet[w] = quiet[w] + 1
            else:
                quiet[w] = 0
            if quiet[w] >= window:
                goal[w] = frame
                done[w] = frame
        if sew != 0:
            gap_at[w] = gap[w]
            if frame + 1 >= close_frames and gap[w] < tol[w]:
                goal[w] = frame
                done[w] = frame

    @wp.kernel
    def freeze(q: wp.array(dtype=wp.vec3), particle: wp.array(dtype=wp.int32), world: wp.array(dtype=wp.int32),
               done: wp.array(dtype=wp.int32), frame: int, snap: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        if done[world[i]] == frame:
            snap[i] = q[particle[i]]

    @wp.kernel
    def set_active(particle: wp.array(dtype=wp.int32), world: wp.array(dtype=wp.int32),
                   done: wp.array(dtype=wp.int32), active: int, flags: wp.array(dtype=wp.int32)):
        i = wp.tid()
        p = particle[i]
        if done[world[i]] == -1:
            flags[p] = flags[p] | active
        else:
            flags[p] = flags[p] & ~active

    @wp.kernel
    def gather(q: wp.array(dtype=wp.vec3), particle: wp.array(dtype=wp.int32), dst: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        dst[i] = q[particle[i]]

    _kernels.k = {"stats": cloth_stats, "gaps": seam_gaps, "update": update_worlds, "freeze": freeze, "gather": gather,
                 "active": set_active}
    return _kernels.k


@dataclass(frozen=True)
class Goal:
    """What finishes a world besides a failure: settling (`settle`, checked from `min_frames`) or,
    while sewing, every stitched pair closer than `tol[w]` m from frame `close_frames` on."""

    settle: SettleConfig | None = None
    min_frames: int = 0
    stitches: Sequence[np.ndarray] | None = None  # per world (S_w, 2) local vertex pairs
    tol: Sequence[float] | None = None
    close_frames: int = 0


class Monitor:
    """Device-side checks of `sim` (a ClothSim) with guards `guard` and goal `goal`. Worlds in
    `skip` (failed in an earlier phase) start finished. Call `after_frame(frame)` after every
    `sim.step_frame()`; `poll()` reads the flags (one small copy); `positions()` at the end."""

    def __init__(self, sim, guard: GuardConfig, goal: Goal, bounds: Sequence[tuple[np.ndarray, np.ndarray]],
                 skip: Sequence[bool] | None = None) -> None:
        wp, k = sim.wp, _kernels()
        self.sim, self.wp, self.k, self.guard, self.goal = sim, wp, k, guard, goal
        dev = sim.model.device
        n_w = len(sim.sizes)
        particle = np.concatenate([np.arange(o, o + n) for o, n in zip(sim.offsets, sim.sizes)]).astype(np.int32)
        world = np.repeat(np.arange(n_w, dtype=np.int32), sim.sizes)
        self.particle, self.world = wp.array(particle, dtype=wp.int32, device=dev), wp.array(world, dtype=wp.int32, device=dev)
        self.n_cloth = wp.array(np.asarray(sim.sizes, np.int32), dtype=wp.int32, device=dev)
        self.lo = wp.array(np.array([b[0] for b in bounds], np.float64), dtype=wp.vec3d, device=dev)
        self.hi = wp.array(np.array([b[1] for b in bounds], np.float64), dtype=wp.vec3d, device=dev)
        i32 = lambda v: wp.array(np.full(n_w, v, np.int32), dtype=wp.int32, device=dev)  # noqa: E731
        f64 = lambda: wp.zeros(n_w, dtype=wp.float64, device=dev)  # noqa: E731
        self.bad, self.moving = i32(0), i32(0)
        self.speed, self.out, self.gap = f64(), f64(), f64()
        self.fail_frame, self.fail_code, self.fail_value = i32(-1), i32(0), f64()
        self.quiet, self.goal_frame = i32(0), i32(-1)
        self.moving_at, self.gap_at = wp.array(np.ones(n_w), dtype=wp.float64, device=dev), f64()
        skip = np.zeros(n_w, bool) if skip is None else np.asarray(skip, bool)
        self.done = wp.array(np.where(skip, -2, -1).astype(np.int32), dtype=wp.int32, device=dev)
        self.prev = wp.clone(sim.state0.particle_q)
        self.snap = wp.zeros(len(particle), dtype=wp.vec3, device=dev)
        wp.launch(k["gather"], dim=len(particle), inputs=[sim.state0.particle_q, self.particle, self.snap], device=dev)
        self.tol = wp.array(np.asarray(goal.tol if goal.tol is not None else np.zeros(n_w), np.float64),
                            dtype=wp.float64, device=dev)
        self._seams = None
        if goal.stitches is not None and sum(len(s) for s in goal.stitches):
            pairs = np.concatenate([np.asarray(s, np.int64) + o for s, o in zip(goal.stitches, sim.offsets)])
            sw = np.repeat(np.arange(n_w, dtype=np.int32), [len(s) for s in goal.stitches])
            self._seams = [wp.array(pairs[:, 0].astype(np.int32), dtype=wp.int32, device=dev),
                           wp.array(pairs[:, 1].astype(np.int32), dtype=wp.int32, device=dev),
                           wp.array(sw, dtype=wp.int32, device=dev)]
        self.frames = 0
        self._retire()

    def _retire(self) -> None:
        """Cloth particles of finished worlds inactive (the solver skips them: a batch costs less
        as its worlds finish), those of running worlds active (a sim reused for another phase)."""
        sim = self.sim
        self.wp.launch(self.k["active"], dim=self.particle.shape[0], device=sim.model.device,
                       inputs=[self.particle, self.world, self.done, int(sim.newton.ParticleFlags.ACTIVE)],
                       outputs=[sim.model.particle_flags])

    def after_frame(self, frame: int) -> None:
        """Launch the checks of the state after `frame` (frames count from 0 within the phase)."""
        wp, k, sim, g = self.wp, self.k, self.sim, self.goal
        dev, q = sim.model.device, sim.state0.particle_q
        for a in (self.bad, self.moving, self.speed, self.out, self.gap):
            a.zero_()
        wp.launch(k["stats"], dim=self.particle.shape[0], device=dev,
                  inputs=[q, sim.state0.particle_qd, self.prev, self.particle, self.world, self.lo, self.hi,
                          float(g.settle.speed) if g.settle else 0.0],
                  outputs=[self.bad, self.speed, self.out, self.moving])
        if self._seams is not None:
            wp.launch(k["gaps"], dim=self._seams[0].shape[0], inputs=[q, *self._seams], outputs=[self.gap], device=dev)
        s = g.settle
        wp.launch(k["update"], dim=len(sim.sizes), device=dev,
                  inputs=[frame, int(frame > 0), int(s is not None), g.min_frames, s.window if s else 0,
                          float(s.moving_fraction) if s else 0.0, int(g.tol is not None), g.close_frames,
                          float(self.guard.max_speed), float(self.guard.max_extent), self.n_cloth, self.tol,
                          self.bad, self.speed, self.out, self.moving, self.gap],
                  outputs=[self.fail_frame, self.fail_code, self.fail_value, self.quiet, self.moving_at, self.gap_at,
                           self.done, self.goal_frame])
        wp.launch(k["freeze"], dim=self.particle.shape[0], inputs=[q, self.particle, self.world, self.done, frame],
                  outputs=[self.snap], device=dev)
        wp.copy(self.prev, q)
        self._retire()
        self.frames = frame + 1

    def poll(self) -> np.ndarray:
        """(W,) bool: the worlds that have finished (failed, met the goal or skipped)."""
        return self.done.numpy() != -1

    def failures(self, phase: str) -> list[str | None]:
        """Per world: why it failed in this phase (the host guard's wording), or None (one read)."""
        g, out = self.guard, []
        for frame, code, value in zip(self.fail_frame.numpy(), self.fail_code.numpy(), self.fail_value.numpy()):
            if frame < 0:
                out.append(None)
                continue
            why = {NAN: "nan: non-finite cloth positions or velocities",
                   SPEED: f"explosion: vertex speed {value:.3g} m/s > {g.max_speed:g}",
                   EXTENT: f"explosion: cloth {value:.3g} m outside the body's bounding box (> {g.max_extent:g})"}
            out.append(f"{why[int(code)]} ({phase} frame {int(frame)})")
        return out

    def positions(self) -> list[np.ndarray]:
        """Per world (N_w, 3) float64: the frozen snapshot of a finished world, else the current
        positions."""
        done = self.done.numpy()
        snap, now = self.snap.numpy().astype(np.float64), self.sim.positions()
        ends = np.cumsum(self.sim.sizes)
        return [snap[e - n:e] if done[w] >= 0 else now[w] for w, (n, e) in enumerate(zip(self.sim.sizes, ends))]

    def goal_frames(self) -> list[int | None]:
        """Per world: the frame its goal was met (settled; seams closed) or None."""
        return [int(f) if f >= 0 else None for f in self.goal_frame.numpy()]

    def end_frames(self) -> list[int]:
        """Per world: frames it ran until it finished (all frames run so far if it has not; 0 for
        a world skipped from the start)."""
        return [int(d) + 1 if d >= 0 else 0 if d == -2 else self.frames for d in self.done.numpy()]

    def moving_fractions(self) -> np.ndarray:
        return self.moving_at.numpy()

    def gaps(self) -> np.ndarray:
        return self.gap_at.numpy()
