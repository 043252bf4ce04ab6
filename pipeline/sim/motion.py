"""Moving bodies for the simulator: a body evaluable at poses, pose interpolation, skinning of
cloth points, and the frame loop that plays a body motion into a running simulation and then
waits for the cloth to settle (shared by draping and posing).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from core.failpoints import failpoint
from model.body.threads import one_torch_thread

from .config import SettleConfig

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class SimBody:
    """The body a garment is draped on and posed with. rest_vertices (V, 3) m (canonical pose),
    faces (F, 3) of the closed skin (e.g. BodyModel.shell_faces), skin_weights (V, J) and
    `evaluator`: thetas (K, J, 3) axis-angle -> (vertices (K, V, 3), transforms (K, J, 4, 4)
    rest -> posed). A static body (no evaluator) can be draped but not posed."""

    rest_vertices: np.ndarray
    faces: np.ndarray
    skin_weights: np.ndarray | None = None
    evaluator: Evaluator | None = None

    @property
    def posable(self) -> bool:
        return self.evaluator is not None and self.skin_weights is not None

    @staticmethod
    def static(vertices: np.ndarray, faces: np.ndarray) -> "SimBody":
        return SimBody(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))

    @staticmethod
    def from_model(model, beta_s, beta_i=None) -> "SimBody":
        """The body of `model` (model.body.BodyModel) at shape beta_s (6,) / identity beta_i."""
        import torch

        beta_s = np.asarray(beta_s, np.float64).reshape(1, -1)
        beta_i = None if beta_i is None else np.asarray(beta_i, np.float64).reshape(1, -1)

        def evaluate(thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            with torch.no_grad(), one_torch_thread():
                out = model.forward(beta_s, beta_i, np.asarray(thetas, np.float64))
            return out.vertices.double().cpu().numpy(), out.transforms.double().cpu().numpy()

        with torch.no_grad(), one_torch_thread():
            rest = model.rest(beta_s, beta_i).rest_vertices[0].double().cpu().numpy()
        return SimBody(rest, np.asarray(model.shell_faces, np.int64),
                       model.skin_weights.detach().double().cpu().numpy(), evaluate)

    def pose(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (K, V, 3), transforms (K, J, 4, 4)) at poses thetas (K, J, 3)."""
        if not self.posable:
            raise ValueError("this body has no pose evaluator (build it with SimBody.from_model)")
        return self.evaluator(np.asarray(thetas, np.float64))

    def point_weights(self, points: np.ndarray) -> np.ndarray:
        """(N, J) skinning weights of rest-pose points near the skin (closest-point interpolation)."""
        from model.body.skin_weights import point_skin_weights

        return point_skin_weights(np.asarray(points, np.float64), self.rest_vertices, self.faces, self.skin_weights)


def smooth_weights(weights: np.ndarray, faces: np.ndarray, iterations: int = 10) -> np.ndarray:
    """Weights (N, J) averaged with their mesh neighbours `iterations` times (faces (F, 3)):
    closest-point weights jump where a panel passes from the arm to the torso, and skinning with
    them would tear the cloth there.

    Each round is one sparse product with the edge list (both directions, duplicates kept) as CSR
    rows in the list's order, which adds the same terms in the same order as a scatter-add over
    the list would, so the result is the same to the bit; only the joints some vertex uses are
    averaged (a zero column stays zero)."""
    import scipy.sparse as sp

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    n = len(weights)
    counts = np.bincount(e[:, 0], minlength=n)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    rows = e[np.argsort(e[:, 0], kind="stable"), 1]  # per vertex, its neighbours in list order
    adjacency = sp.csr_matrix((np.ones(len(e)), rows, indptr), shape=(n, n))
    degree = np.maximum(counts.astype(np.float64), 1.0)[:, None]
    w = np.array(weights, np.float64)
    used = np.flatnonzero(np.any(w != 0.0, axis=0))
    part = w[:, used]
    for _ in range(iterations):
        part = 0.5 * part + 0.5 * (adjacency @ part) / degree
    w[:, used] = part
    return w


def skin_points(points: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Linear blend skinning of points (N, 3) with weights (N, J) and transforms (J, 4, 4)."""
    blend = (weights @ transforms.reshape(len(transforms), 16)).reshape(-1, 4, 4)  # (N, 4, 4)
    return np.einsum("nab,nb->na", blend[:, :3, :3], points) + blend[:, :3, 3]


def interpolate_poses(theta0: np.ndarray, theta1: np.ndarray, n: int) -> np.ndarray:
    """(n, J, 3) poses from theta0 (J, 3) towards theta1, the last one equal to theta1: per-joint
    quaternion slerp at smoothstep times (the body starts and stops gently)."""
    from core.rotations import quat_to_rotvec, rotvec_to_quat, slerp

    s = np.arange(1, n + 1) / n
    t = s * s * (3.0 - 2.0 * s)
    q0, q1 = rotvec_to_quat(theta0), rotvec_to_quat(theta1)
    q = slerp(np.broadcast_to(q0, (n,) + q0.shape), np.broadcast_to(q1, (n,) + q1.shape),
              np.broadcast_to(t[:, None], (n, q0.shape[0])))
    return quat_to_rotvec(q)


def skin_under(body: SimBody, cloth_rest: np.ndarray) -> np.ndarray:
    """(K,) sorted ids of the body's rest vertices nearest to the cloth's vertices cloth_rest (N, 3)
    (both in the canonical pose): the skin the garment lies on, whose motion the cloth must follow."""
    from scipy.spatial import cKDTree

    return np.unique(cKDTree(body.rest_vertices).query(np.asarray(cloth_rest, np.float64))[1])


def skin_speed(body: SimBody, under: np.ndarray, theta0: np.ndarray, theta1: np.ndarray, frames: int,
               frame_dt: float) -> float:
    """Peak speed (m/s) of the skin vertices `under` while the body moves from theta0 to theta1
    (J, 3) over `frames` frames of `frame_dt` s (`interpolate_poses`)."""
    thetas = np.concatenate([np.asarray(theta0, np.float64)[None], interpolate_poses(theta0, theta1, frames)])
    v = body.pose(thetas)[0][:, under]  # (frames + 1, K, 3)
    return float(np.linalg.norm(np.diff(v, axis=0), axis=2).max(initial=0.0)) / frame_dt


def motion_frames(body: SimBody, under: np.ndarray, theta0: np.ndarray, theta1: np.ndarray, least: int,
                  max_speed: float, most: int, frame_dt: float) -> tuple[int, float]:
    """(frames, peak skin speed m/s at that many frames) of the motion theta0 -> theta1: `least`
    frames, or as many more (at most `most`) as keep the skin under the garment (`under`) at or
    below `max_speed`. The path is the same at any frame count and its speed falls about as
    1/frames, so each step scales the count by the excess and measures again (one or two steps)."""
    n, speed = least, skin_speed(body, under, theta0, theta1, least, frame_dt)
    while speed > max_speed and n < most:
        n = min(most, max(n + 1, int(np.ceil(n * speed / max_speed))))
        speed = skin_speed(body, under, theta0, theta1, n, frame_dt)
    return n, speed


POLL_EVERY = {"cpu": 1}  # frames between the host's reads of the finished flags, per device kind
POLL_EVERY_DEFAULT = 10  # GPUs: a read synchronises the device; results do not depend on it


@dataclass
class PhaseEnd:
    """How each world's phase ended: `settled[w]` the frame its goal was met (None if never),
    `frames[w]` the frames it ran until it finished (or all of the phase), `moving[w]` its
    moving fraction then, `gaps[w]` its largest seam gap then (sewing)."""

    settled: list
    frames: list
    moving: np.ndarray
    gaps: np.ndarray


def run_phase(sim, run, phase: str, goal, max_frames: int,
              before_frame: Callable[[int], None] | None = None) -> tuple[list[np.ndarray], PhaseEnd]:
    """Step `sim` up to `max_frames` frames, `before_frame(frame)` before each, with the device
    checks of `pipeline.sim.monitor` (guards `run.guard`, `goal`) after each, until every world
    has finished. Failures go into `run.failure` (worlds failed in an earlier phase start
    finished). Returns (positions per world (N_w, 3), frozen where the world finished; PhaseEnd)."""
    from .monitor import Monitor

    mon = Monitor(sim, run.guard, goal, run.bounds, skip=[f is not None for f in run.failure])
    every = POLL_EVERY.get(sim.model.device.alias.split(":")[0], POLL_EVERY_DEFAULT)
    for frame in range(max_frames if not mon.poll().all() else 0):  # nothing to do if all failed before
        if before_frame:
            before_frame(frame)
        sim.step_frame()
        failpoint("sim.frame")  # fault-injection tests kill the drape's process here
        mon.after_frame(frame)
        if (frame + 1) % every == 0 or frame + 1 == max_frames:
            finished = mon.poll()
            if run.progress:
                run.progress(phase, frame, {"finished": int(finished.sum())})
            if finished.all():
                break
    for w, why in enumerate(mon.failures(phase)):
        if run.failure[w] is None:
            run.failure[w] = why
    end = PhaseEnd(mon.goal_frames(), mon.end_frames(), mon.moving_fractions(), mon.gaps())
    return mon.positions(), end


def play_and_settle(sim, run, phase: str, motions: list[np.ndarray] | None, settle: SettleConfig,
                    max_frames: int, min_frames: int, on_frame: Callable[[int], None] | None = None):
    """Play per-world body motions (K, V, 3) (one vertex array per frame, all worlds the same K;
    uploaded to the device once) into `sim`, then keep stepping until every live world settled
    or `max_frames` frames in all (`run_phase`). Returns (positions per world at its settling
    frame or the end, PhaseEnd)."""
    from .monitor import Goal

    k = sim.load_motions(motions) if motions else 0

    def before(frame: int) -> None:
        if k and frame <= k:
            sim.body_frame(frame)  # frame k: the bodies stop (zero surface velocity)
        if on_frame:
            on_frame(frame)

    return run_phase(sim, run, phase, Goal(settle=settle, min_frames=max(min_frames, k)), max(max_frames, k), before)
