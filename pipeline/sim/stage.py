"""Stages `drape` and `pose`: Newton cloth on each (pattern, body), then at each target pose.

`drape` files per sample (canonical pose, metres):
  garment.npz     the welded garment (vertices, faces, face_uv, weld_map, ...; ClothMesh)
  garment.ply     the same mesh
  drape.png       front | back picture
A sample that explodes or fails the quality gate (`quality` thresholds) is retried once with
safer settings (`safer`: cloth self-contact on, or more substeps and iterations where it already
was); if it still fails it is kept, rejected, with its metrics and reason, and excluded downstream.
A garment that sewing left tangled far beyond the gate (`sim.sew.max_tangle`) is rejected at once,
without the retry (`Rejected(final=True)`): its placement is broken, no setting cures it.

`pose` files per sample (one sample per drape; all its poses run as worlds of one model, and with
`batch_size` > 1 those of several drapes too):
  pose_<name>.npz  garment_vertices (M, 3), body_vertices (V, 3), theta (J, 3), float32
  poses.json       per pose: metrics, quality and ok / reason
  strip.png        one front view per pose
Poses that fail the gate are marked not ok in poses.json (downstream skips them); a sample whose
every pose fails is rejected. A garment that needed self-contact to drape keeps it while posed;
a long-hanging garment keeps the drape's substeps (`with_drape_settings`);
otherwise a pose that fails is posed once more with what its failure calls for (`pose_and_judge`:
self-contact for interpenetrating folds, 1.5x the settling budget for an unsettled pose).
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from core.config import doc_field
from pipeline import ids
from pipeline.dag.stage import Rejected, Sample, Stage, register

from . import artifact as files
from .config import DrapeConfig, PoseConfig, QualityThresholds, with_self_contact


def _json(path, data) -> None:
    path.write_text(json.dumps(data, indent=1, sort_keys=True, default=float) + "\n")


def _posable_body(body_artifact, ctx):
    from pipeline.bodies.artifact import BodyArtifact, body_model

    from .motion import SimBody

    body = BodyArtifact(body_artifact)
    model = body_model(ctx)  # the collider is evaluated on the host; the cloth runs on `device`
    return SimBody.from_model(model, body.beta_s(model.shape_labels), body.beta_i), model


def safer(cfg: DrapeConfig) -> DrapeConfig:
    """The retry's settings. Without cloth self-contact: self-contact on (used where the welded
    start is untangled, see SelfContactConfig.max_start_tangle), 1.5x the iterations and 1.5x the
    settling budget (the usual first failure is a flared or long garment whose folds pass through
    each other; self-contact costs ~1.7-2.3x per frame, so only those pay for it). With
    self-contact already on: twice the substeps and 1.5x the iterations (slower, more stable)."""
    if not cfg.self_contact.enabled:
        settle = dataclasses.replace(cfg.settle, max_frames=int(cfg.settle.max_frames * 1.5))
        solver = dataclasses.replace(cfg.solver, iterations=int(cfg.solver.iterations * 1.5))
        return dataclasses.replace(with_self_contact(cfg), settle=settle, solver=solver)
    solver = dataclasses.replace(cfg.solver, substeps=cfg.solver.substeps * 2,
                                 iterations=int(cfg.solver.iterations * 1.5))
    return dataclasses.replace(cfg, solver=solver)


@dataclasses.dataclass(frozen=True, kw_only=True)
class DrapeStageConfig:
    sim: DrapeConfig = doc_field("material, contact, solver, sewing, pins, settling, guards", default_factory=DrapeConfig)
    quality: QualityThresholds = doc_field("quality gate", default_factory=QualityThresholds)
    preview: bool = doc_field("write drape.png", True)
    batch_size: int = doc_field("garments per Newton model (worlds simulated together, one task): 1 on the CPU "
                                "unless set; batches are fixed chunks of the plan, and a world's result does "
                                "not depend on its batch mates", 1)

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")


@register
class Drape(Stage):
    name = "drape"
    # 6: collision resolution before the gate; a tangled start fails at once; 7: a push that lands
    # across a crease is pushed again, nearer the skin; 8: a start with collapsed triangles (a
    # push that met itself) builds, where it used to fail its whole batch; 9: the collision pass draws
    # the inside vertices out by springs while it settles
    code_version = "9"
    Config = DrapeStageConfig
    inputs = ("patterns", "bodies")
    retries = 1  # ... with `safer` settings (config_for_attempt), also after a rejection
    retry_rejected = True
    isolate = True  # a simulator crash ends one process, not the worker
    # The wall-clock safety net (not keyed; its expiry is a retryable failure, never a rejection):
    # ~10x a quiet CPU drape of the default T-shirt, so only a hung or starved process hits it.
    timeout_s = 1800.0
    dependencies = ("numpy", "torch", "warp-lang", "newton", "libigl")
    uses_gpu = True

    def samples(self, cfg, upstream):
        return [Sample(id=p, inputs={"patterns": (p,), "bodies": (ids.split(p)[1],)}) for p in upstream["patterns"]]

    def config_for_attempt(self, cfg: DrapeStageConfig, attempt: int) -> DrapeStageConfig:
        return cfg if attempt == 0 else dataclasses.replace(cfg, sim=safer(cfg.sim))

    def batch_size(self, cfg: DrapeStageConfig) -> int:
        return cfg.batch_size

    def run(self, cfg: DrapeStageConfig, inputs, ctx):
        from pipeline.patterns.artifact import read_box_mesh

        from . import drape

        body, model = _posable_body(inputs["bodies"][0], ctx)
        res = drape(read_box_mesh(inputs["patterns"][0]), body, cfg.sim, device=ctx.device)
        return self._finish(cfg, res, body, model, ctx)

    def run_batch(self, cfg: DrapeStageConfig, inputs, ctxs):
        """Every member's garment as a world of one Newton model (`drape_batch`); a member whose
        inputs cannot be read fails alone, one whose world explodes is rejected alone."""
        from pipeline.patterns.artifact import read_box_mesh

        from . import DrapeItem, drape_batch

        items, members, out = [], [], [None] * len(ctxs)
        for k, (inp, ctx) in enumerate(zip(inputs, ctxs)):
            try:
                body, model = _posable_body(inp["bodies"][0], ctx)
                items.append(DrapeItem(read_box_mesh(inp["patterns"][0]), body))
                members.append((k, body, model))
            except Exception as exc:  # that member's own bad input
                out[k] = exc
        if items:
            for (k, body, model), res in zip(members, drape_batch(items, cfg.sim, device=ctxs[0].device)):
                try:
                    out[k] = self._finish(cfg, res, body, model, ctxs[k])
                except Exception as exc:  # Rejected (kept with its files) or a failure of this member
                    out[k] = exc
        return out

    @staticmethod
    def _finish(cfg: DrapeStageConfig, res, body, model, ctx) -> dict:
        """Judge a drape result and write the sample's files; Rejected when it fails the gate."""
        from core.meshio import write_ply

        from . import judge_drape, write_drape_png

        ok, reason, metrics = judge_drape(res, body.rest_vertices, model.shell_faces, cfg.quality, attempt=ctx.attempt)
        metrics = json.loads(json.dumps(metrics, default=float))
        if res.failure:  # nothing to keep; the engine retries with safer settings unless the start is broken
            raise Rejected(reason, metrics, final=bool(metrics.get("broken_start")))
        res.garment.write_npz(ctx.out_dir / files.GARMENT)
        write_ply(ctx.out_dir / files.GARMENT_PLY, res.garment.vertices, res.garment.faces)
        if cfg.preview:
            write_drape_png(ctx.out_dir / files.DRAPE_PNG, body.rest_vertices, model.shell_faces,
                            res.garment.vertices, res.garment.faces)
        if not ok:
            raise Rejected(reason, metrics)  # kept with its files (the last attempt's) for inspection
        return metrics


@dataclasses.dataclass(frozen=True, kw_only=True)
class PoseStageConfig:
    poses: tuple[str, ...] = doc_field("named target poses (model.body.poses: t_pose, walk, sit, arms_up)", ("walk",))
    random_poses: int = doc_field("extra random poses within the joint limits, the same for every garment", 0)
    random_scale: float = doc_field("scale of the random poses' joint ranges (0-1)", 0.5)
    sim: PoseConfig = doc_field("motion and settling at each pose", default_factory=PoseConfig)
    quality: QualityThresholds = doc_field("quality gate per pose", default_factory=QualityThresholds)
    batch_size: int = doc_field("garments posed together (all their poses are worlds of one Newton model, one "
                                "task): 1 on the CPU unless set; fixed chunks of the plan, as drape's", 1)

    def __post_init__(self) -> None:
        from model.body.poses import POSE_NAMES

        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        bad = [p for p in self.poses if p not in POSE_NAMES]
        if bad:
            raise ValueError(f"poses: unknown pose(s) {bad}; named poses: {list(POSE_NAMES)}")
        if not self.poses and self.random_poses < 1:
            raise ValueError("give at least one pose (poses or random_poses)")


def _targets(cfg: PoseStageConfig, shared_rng) -> dict[str, np.ndarray]:
    from model.body.poses import named_pose, random_pose

    targets = {p: named_pose(p) for p in cfg.poses}
    if cfg.random_poses:
        thetas = random_pose(shared_rng("poses"), cfg.random_poses, scale=cfg.random_scale)
        targets.update({f"random{k:03d}": thetas[k] for k in range(cfg.random_poses)})
    return targets


def with_drape_settings(cfg: PoseConfig, drape_metrics: dict) -> PoseConfig:
    """The pose settings with what the drape needed: cloth self-contact on where its `safer` retry
    turned it on (folds that had to be kept apart while settling must stay apart while the body
    moves), and at least the drape's substeps (a long-hanging garment, `draping.solver_for`)."""
    d = cfg.drape
    if drape_metrics.get("self_contact") and not d.self_contact.enabled:
        d = with_self_contact(d)
    substeps = int(drape_metrics.get("substeps", 0))
    if substeps > d.solver.substeps:
        d = dataclasses.replace(d, solver=dataclasses.replace(d.solver, substeps=substeps))
    return cfg if d == cfg.drape else dataclasses.replace(cfg, drape=d)


@register
class Pose(Stage):
    name = "pose"
    # 6: collision resolution before the gate; 7: pushes across a crease retried; 8: collapsed starts build;
    # 9: fast motions played over more frames (PoseConfig.max_skin_speed); 10: the collision pass draws
    # the inside vertices out by springs while it settles
    code_version = "10"
    Config = PoseStageConfig
    inputs = ("drape", "bodies")
    isolate = True
    timeout_s = 1800.0  # safety net only (see Drape)
    dependencies = ("numpy", "torch", "warp-lang", "newton", "libigl")
    uses_gpu = True

    def samples(self, cfg, upstream):
        return [Sample(id=d, inputs={"drape": (d,), "bodies": (ids.split(d)[1],)}) for d in upstream["drape"]]

    def batch_size(self, cfg: PoseStageConfig) -> int:
        return cfg.batch_size

    def run(self, cfg: PoseStageConfig, inputs, ctx):
        return self._unwrap(self.run_batch(cfg, [inputs], [ctx])[0])

    @staticmethod
    def _unwrap(result):
        if isinstance(result, BaseException):
            raise result
        return result

    def run_batch(self, cfg: PoseStageConfig, inputs, ctxs):
        """Every pose of every member's garment as a world of one Newton model per setting
        (`pose_and_judge_batch`); a member whose inputs cannot be read fails alone."""
        from .posing import PoseJob, check_job, pose_and_judge_batch

        jobs, members, out = [], [], [None] * len(ctxs)
        for k, (inp, ctx) in enumerate(zip(inputs, ctxs)):
            try:
                body, model = _posable_body(inp["bodies"][0], ctx)
                drape = inp["drape"][0]
                job = PoseJob(files.read_garment(drape), body, _targets(cfg, ctx.shared_rng),
                              with_drape_settings(cfg.sim, drape.metrics))
                check_job(job)  # a bad garment fails its member, not the batch
                jobs.append(job)
                members.append((k, model))
            except Exception as exc:  # that member's own bad input
                out[k] = exc
        if jobs:
            results = pose_and_judge_batch(jobs, [m.shell_faces for _, m in members], cfg.quality,
                                           device=ctxs[0].device)
            for (k, model), job, (frames, report) in zip(members, jobs, results):
                try:
                    out[k] = self._finish(frames, report, job.garment, model, ctxs[k])
                except Exception as exc:  # Rejected (kept with its files) or a failure of this member
                    out[k] = exc
        return out

    @staticmethod
    def _finish(frames, report, garment, model, ctx) -> dict:
        """Write one sample's pose files; Rejected when no pose passed the gate."""
        from . import write_strip_png

        for f in frames:
            if not f.failure:
                np.savez(ctx.out_dir / files.pose_file(f.name), garment_vertices=f.garment_vertices.astype(np.float32),
                         body_vertices=f.body_vertices.astype(np.float32), theta=f.theta.astype(np.float32))
        report = json.loads(json.dumps(report, default=float))
        _json(ctx.out_dir / files.POSES, report)
        good = [f for f in frames if report[f.name]["ok"]]
        if good:
            write_strip_png(ctx.out_dir / files.STRIP_PNG, [(f.body_vertices, f.garment_vertices) for f in good],
                            model.shell_faces, garment.faces)
        metrics = {"poses": len(frames), "ok_poses": len(good)}
        if not good:
            raise Rejected("no pose passed the quality gate: " +
                           "; ".join(f"{n}: {e['reason']}" for n, e in report.items()), metrics)
        return metrics
