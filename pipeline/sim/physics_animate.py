"""`nabc model animate --physics`: a sample's garment simulated on its moving body along a clip,
judged per frame by the `pose` stage's gates and compared with the pose-space animation.

    report = animate_physics(model, sample, thetas, out, PhysicsConfig(), body_model)

The garment comes apart from the body (`pipeline.sim.fitted`), the Anny body at the sample's
shape plays the clip (`pipeline.sim.clip.play_clip`: lead-in, then the clip in chunks) with its
arms raised where they would trap the cloth (`pipeline.sim.arm_clearance`, `PhysicsConfig.arms`;
the pose-space baseline plays the same motion), and per frame:
  - `raw`: the cloth as simulated, its vertices inside the body (`quality.inside_points`: count,
    deepest, in two overlapping body parts);
  - the written frame: the raw cloth with those vertices pushed out (`resolve.push_out`, the last
    step of the pose stage's collision pass, without its settling: settling would stop the
    motion), judged by the pose gate (`gate`: `quality.garment_metrics`, penetration, crossing
    edges, self-intersection, stretch; `check_quality`). `ok_raw` is that verdict with the raw
    frame's penetration (the push moves only the vertices inside; the self-intersection test,
    most of a frame's judging time, runs once per frame);
  - `pose_space`: the mean and largest distance (m) of each garment vertex to the same vertex in
    the pose-space animation (`compose.clothed_body`: the model's deformation fields and collision
    fix on the same canonical vertices, the path `nabc model animate` takes; its time is the
    baseline the benchmark compares with).
The simulation is the pose stage's with `PhysicsConfig.iterations` VBD iterations (see there).
Files (written into `<out's parent>/.<out's name>.partial`, renamed to `out` when complete, as
`model.fit.outputs` does): frames/frameNNNN_body|garment.<fmt> (every `every`-th frame), garment_rest.npz (the cloth
as simulated: rest metric, labels), physics.json (settings, garment, per-frame metrics, summary,
timings), physics_strip.png and physics_vs_pose.png (up to 8 frames, physics above pose space).
"""
from __future__ import annotations

import dataclasses
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from core.config import doc_field
from core.files import replace_folder

from .arm_clearance import ArmClearance
from .config import PoseConfig, QualityThresholds
from .remesh import CleanConfig

Progress = Callable[[str], None]


@dataclass(frozen=True, kw_only=True)
class PhysicsConfig:
    """Settings of a physics animation (budgets in frames)."""

    pose: PoseConfig = doc_field("the pose stage's motion schedule for the lead-in, its settling and the cloth, "
                                 "contact, solver and collision settings", default_factory=PoseConfig)
    quality: QualityThresholds = doc_field("the pose gate, per frame", default_factory=QualityThresholds)
    clean: CleanConfig = doc_field("garment clean-up before simulation", default_factory=CleanConfig)
    arms: ArmClearance = doc_field("room for the cloth between the arms and the body: each arm raised just enough "
                                   "along the clip (`pipeline.sim.arm_clearance`)", default_factory=ArmClearance)
    self_contact: bool = doc_field("cloth self-contact (1.7-2.3x per frame; the pose stage turns it on for its "
                                   "retry)", False)
    iterations: int = doc_field(
        "VBD iterations per step, in place of the pose stage's 10: a fitted garment's rest shape is its worn shape "
        "on a fine mesh, and at 10 its few tightest edges crept from 1.59x to 1.88x over a 4 s walk (front "
        "neckline of a 5k-vertex fitted T-shirt: 63 of 240 frames under the 1.75 gate); at 20 they stay at "
        "1.72x (240 of 240), 1.7x the simulation time (`benchmarks/physics_animate.py`)", 20)
    chunk_frames: int = doc_field("clip frames simulated per chunk (one upload of body frames, one progress line)", 60)
    every: int = doc_field("write every k-th frame's meshes (all frames are simulated and judged)", 1)
    resolution: int = doc_field("extraction grid of the canonical garment and body", 128)
    strip_frames: int = doc_field("frames in the pictures", 8)

    def __post_init__(self) -> None:
        if min(self.chunk_frames, self.every, self.strip_frames, self.iterations) < 1 or self.resolution < 8:
            raise ValueError("chunk_frames, every, strip_frames and iterations must be >= 1 and resolution >= 8")


def judge_frame(cloth, x: np.ndarray, body_v: np.ndarray, body_f: np.ndarray, cfg: PhysicsConfig
                ) -> tuple[np.ndarray, dict]:
    """(written vertices (N, 3), entry) of one simulated frame x (N, 3) of `cloth` on the posed body
    (body_v (V, 3), body_f): entry = {raw, ok_raw, reason_raw, pushed, gate, ok, reason} (module doc)."""
    from .quality import check_quality, garment_metrics, inside_points
    from .resolve import push_offset, push_out

    ids, depth, overlap = inside_points(body_v, body_f, x)
    raw = {"penetrating": int(len(ids)), "max_depth": float(depth.max(initial=0.0)), "in_body_overlap": overlap}
    if len(ids):
        x = push_out(x, ids, body_v, body_f, push_offset(cfg.pose.drape))
    gate = garment_metrics(cloth, body_v, body_f, x)
    ok, why = check_quality(gate, cfg.quality)
    ok_raw, why_raw = check_quality({**gate, **raw}, cfg.quality)
    return x, {"raw": raw, "ok_raw": ok_raw, "reason_raw": why_raw, "pushed": int(len(ids)), "gate": gate, "ok": ok,
               "reason": why}


class _PoseSpace:
    """The pose-space animation of the simulated garment's own canonical vertices (and the model's
    body), frame by frame, timed."""

    def __init__(self, model, sample, canonical_garment, body_model, grid) -> None:
        from model.generate import codes, compose

        t0 = time.perf_counter()
        self.model, self.sample, self.grid = model, sample, grid
        self.canonical = (compose.body_mesh(model, sample.z_i, grid), canonical_garment)
        self.joints = codes.rest_joints(np.asarray(sample.beta_s)[None], body_model)[0]
        self.setup_seconds = time.perf_counter() - t0  # the extraction of the canonical body, once
        self.seconds = 0.0  # the frames' deformations and collision fixes

    def frame(self, theta: np.ndarray):
        from model.generate import compose

        t0 = time.perf_counter()
        s = self.sample
        out = compose.clothed_body(self.model, s.z_i, s.z_c, s.beta_s, theta, self.joints, self.grid,
                                   canonical=self.canonical)
        self.seconds += time.perf_counter() - t0
        return out


def _pictures(tmp: Path, picked: dict, body_f: np.ndarray, garment_f: np.ndarray) -> list[str]:
    """physics_strip.png and physics_vs_pose.png of the picked frames {k: (body_v, cloth_v, pose-space
    ClothedBody)}: front views at one common scale."""
    from PIL import Image, ImageDraw

    from model.generate.render import BODY_RGB, GARMENT_RGB, render_meshes

    keys = sorted(picked)
    phys = [((picked[k][0], body_f), (picked[k][1], garment_f)) for k in keys]
    pose = [(picked[k][2].body, picked[k][2].garment) for k in keys]
    allv = np.concatenate([m[0] for pair in phys + pose for m in pair if len(m[0])])
    bounds = (allv.min(0), allv.max(0))

    def row(pairs):
        tiles = [render_meshes(list(p), [BODY_RGB, GARMENT_RGB], 256, bounds) for p in pairs]
        return np.concatenate([t[:, : t.shape[1] // 2] for t in tiles], axis=1)

    top, bottom = row(phys), row(pose)
    Image.fromarray(top).save(tmp / "physics_strip.png")
    both = Image.fromarray(np.concatenate([top, np.full((6, top.shape[1], 3), 255, np.uint8), bottom]))
    draw = ImageDraw.Draw(both)
    for k, key in enumerate(keys):
        draw.text((k * (top.shape[1] // len(keys)) + 4, 4), f"physics {key}", fill=(0, 0, 0))
        draw.text((k * (top.shape[1] // len(keys)) + 4, top.shape[0] + 10), f"pose space {key}", fill=(0, 0, 0))
    both.save(tmp / "physics_vs_pose.png")
    return ["physics_strip.png", "physics_vs_pose.png"]


def _summary(frames: list[dict], failure: str | None, total: int) -> dict:
    """Pass counts and extremes over the judged frames."""
    def peak(part, key):
        return max((f[part][key] for f in frames), default=float("nan"))

    return {"frames": total, "simulated": len(frames), "failure": failure,
            "passed": sum(f["ok"] for f in frames), "passed_raw": sum(f["ok_raw"] for f in frames),
            "all_passed": failure is None and len(frames) == total and all(f["ok"] for f in frames),
            "max_penetrating_raw": peak("raw", "penetrating"), "max_depth_raw_m": peak("raw", "max_depth"),
            "max_crossing_edges": peak("gate", "crossing_edges"),
            "max_self_intersection_ratio": peak("gate", "self_intersection_ratio"),
            "max_stretch": peak("gate", "max_stretch"), "max_mean_stretch": peak("gate", "mean_stretch"),
            "pose_space_mean_m": float(np.mean([f["pose_space"]["mean_m"] for f in frames])) if frames else None,
            "pose_space_max_m": peak("pose_space", "max_m"), "peak_skin_speed": peak("motion", "skin_speed"),
            "first_failed": next((f["frame"] for f in frames if not f["ok"]), None)}


def _judge_chunk(chunk, fg, thetas, space: _PoseSpace, cfg: PhysicsConfig, frame_dt: float, files: Path,
                 mesh_format: str, picked: dict, timings: dict) -> list[dict]:
    """Per frame of a ClipChunk: the gates (`judge_frame`), the pose-space difference, the frame's
    meshes (every `cfg.every`-th) and, for the picture frames already in `picked` (as None), the
    meshes to draw. Returns the frames' entries; adds to timings' judge_s and write_s."""
    from core.meshio import write_mesh

    entries = []
    for k, (x, bv, speed) in enumerate(zip(chunk.garment, chunk.body, chunk.skin_speed)):
        f = chunk.start + k
        t0 = time.perf_counter()
        x, entry = judge_frame(fg.cloth, x, bv, fg.body.faces, cfg)
        timings["judge_s"] += time.perf_counter() - t0
        ps = space.frame(thetas[f])
        d = np.linalg.norm(x - ps.garment[0], axis=1)
        entry.update(frame=f, time_s=f * frame_dt, motion={"skin_speed": float(speed)},
                     pose_space={"mean_m": float(d.mean()), "max_m": float(d.max())})
        entries.append(entry)
        t1 = time.perf_counter()
        if f % cfg.every == 0:
            write_mesh(files / f"frame{f:04d}_body.{mesh_format}", bv, fg.body.faces)
            write_mesh(files / f"frame{f:04d}_garment.{mesh_format}", x, fg.cloth.faces)
        if f in picked:
            picked[f] = (bv, x, ps)
        timings["write_s"] += time.perf_counter() - t1
    return entries


def _chunk_line(c: int, n_chunks: int, chunk, done: list[dict], total: int) -> str:
    """One progress line per chunk."""
    last = chunk.start + len(chunk.garment) - 1
    return (f"chunk {c + 1}/{n_chunks}: frames {chunk.start}-{last} of {total}, simulated in {chunk.seconds:.1f} s, "
            f"gate passed {sum(e['ok'] for e in done)}/{len(done)} (raw {sum(e['ok_raw'] for e in done)}), "
            f"pose-space difference up to {max(e['pose_space']['max_m'] for e in done) * 100:.1f} cm"
            + (f"; failed: {chunk.failure}" if chunk.failure else ""))


def animate_physics(model, sample, thetas: np.ndarray, out: Path | str, cfg: PhysicsConfig = PhysicsConfig(),
                    body_model=None, device: str = "cpu", mesh_format: str = "ply", progress: Progress | None = None,
                    clip: dict | None = None) -> dict:
    """Simulate `sample`'s garment (a resolved Sample of `model`) on its body along thetas (T, J, 3)
    rad at 1 / cfg.pose.drape.solver.frame_dt frames per second and write the module doc's files into
    `out`. body_model: model.body.BodyModel (default: the process's); clip: what the thetas came
    from, for the report. Returns the report (physics.json's content). GarmentError (a ValueError)
    for a sample without a garment; ValueError for bad thetas."""
    from core.files import write_json_atomic
    from model.extract.grid import GridConfig

    from .arm_clearance import clear_arms
    from .clip import clip_settings, play_clip
    from .fitted import fitted_garment

    t_start = time.perf_counter()
    thetas = np.asarray(thetas, np.float64)
    if thetas.ndim != 3 or len(thetas) < 1 or not np.isfinite(thetas).all():
        raise ValueError(f"the clip's poses must be finite (T, J, 3) axis-angles with T >= 1, got {thetas.shape}")
    if body_model is None:
        from pipeline.bodies.artifact import body_model as default_body

        body_model = default_body()
    grid = GridConfig(resolution=cfg.resolution)
    d = cfg.pose.drape
    d = dataclasses.replace(d, self_contact=dataclasses.replace(d.self_contact, enabled=cfg.self_contact),
                            solver=dataclasses.replace(d.solver, iterations=cfg.iterations))
    pose_cfg = dataclasses.replace(cfg.pose, drape=d)
    fg = fitted_garment(model, sample, body_model, grid, pose_cfg.drape, cfg.clean, device)
    pose_cfg = clip_settings(fg.cloth, pose_cfg)
    thetas, arms = clear_arms(fg.body, thetas, cfg.arms)  # the pose-space baseline plays the same motion
    if progress and arms["raised_frames"] != [0, 0]:
        progress(f"arms raised up to {arms['max_degrees'][0]:.1f} / {arms['max_degrees'][1]:.1f} deg (left / right) "
                 f"so that the forearms keep {cfg.arms.distance * 100:.0f} cm from the body "
                 f"(closest {arms['min_gap_before_m'][0] * 100:.1f} / {arms['min_gap_before_m'][1] * 100:.1f} cm)")
    space = _PoseSpace(model, sample, (fg.canonical, fg.cloth.faces), body_model, grid)
    prepared = time.perf_counter() - t_start
    out = Path(out).resolve()
    tmp = out.parent / f".{out.name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "frames").mkdir(parents=True)
    fg.cloth.write_npz(tmp / "garment_rest.npz")
    total, dt = len(thetas), pose_cfg.drape.solver.frame_dt
    picked = dict.fromkeys(np.linspace(0, total - 1, min(cfg.strip_frames, total)).round().astype(int).tolist())
    frames, lead_in, failure = [], None, None
    timings = {"simulate_s": 0.0, "lead_in_s": 0.0, "judge_s": 0.0, "write_s": 0.0}  # pose space: space.seconds
    n_chunks = 1 + -(-(total - 1) // cfg.chunk_frames)
    for c, chunk in enumerate(play_clip(fg.cloth, fg.body, thetas, pose_cfg, cfg.chunk_frames, device, fg.anchors)):
        timings["simulate_s"] += chunk.seconds
        if chunk.lead_in is not None:
            lead_in, timings["lead_in_s"] = chunk.lead_in, chunk.seconds
        failure = chunk.failure
        done = _judge_chunk(chunk, fg, thetas, space, cfg, dt, tmp / "frames", mesh_format, picked, timings)
        frames += done
        if progress:
            progress(_chunk_line(c, n_chunks, chunk, done, total))
    picked = {k: v for k, v in picked.items() if v is not None}  # frames after a failure were not simulated
    names = _pictures(tmp, picked, fg.body.faces, fg.cloth.faces) if picked else []
    report = {"settings": {"config": dataclasses.asdict(cfg), "pose_config_used": dataclasses.asdict(pose_cfg),
                           "device": device, "mesh_format": mesh_format, "fps": 1.0 / dt, "clip": clip or {}},
              "garment": {**fg.report, "vertices": fg.cloth.n_vertices, "faces": int(len(fg.cloth.faces)),
                          "substeps": pose_cfg.drape.solver.substeps, "self_contact": cfg.self_contact},
              "arm_clearance": arms,
              "lead_in": lead_in, "summary": _summary(frames, failure, total), "frames": frames,
              "timings": {**timings, "prepare_s": prepared, "pose_space_s": space.seconds,
                          "pose_space_setup_s": space.setup_seconds, "total_s": time.perf_counter() - t_start,
                          "clip_frame_s": (timings["simulate_s"] - timings["lead_in_s"]) / max(len(frames) - 1, 1)},
              "files": names + ["garment_rest.npz", "frames/"]}
    write_json_atomic(tmp / "physics.json", report, allow_nan=True)
    replace_folder(tmp, out)
    return report
