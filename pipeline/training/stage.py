"""Stage `train`: a small four-space model trained from the run's shard dataset (every stage's
step count of the small config, times `scale`: the same model on a quiet or a busy machine), then
its bodies and garments extracted and pictured (`model.train.small.train_small`).

Files (one sample, `model`; see model.train.checkpoint and model.train.small):
  model/model.safetensors, model/model.json   the trained model (loads with `nabc model ...`)
  model/curves.png, model/history.json        training curves
  model/meshes/body_<identity>.ply            each identity's body, mean shape, canonical pose
  model/meshes/garment_<garment>.ply          each garment on the mean shape
  model/preview_<garment>.png                 identity 0 wearing each garment
  model/summary.json                          times, final losses; per extracted mesh against its
                                              training mesh: chamfer, F@1cm, the largest component's
                                              area share; per garment its boundary loops, its
                                              design's openings (its drape's loops), holes and the
                                              largest hole's area ("whole": at most 2 extra loops,
                                              none over 1 cm^2; model.extract.meshops.hole_report)
The reference meshes for the chamfer figures come from the `bodies` (mean-shape identity) and
`canon` (garment on the mean shape) samples the dataset was made of.
A space the config `require`s but the shard dataset has no records for is a rejection naming the
space and the upstream data it lacks (e.g. every drape rejected: no clothing, no pose); the
trainer would otherwise skip that model stage and hand back a model without it.
A killed run retrains from the start (a few minutes at the demo's size): the store keeps
finished samples only. `nabc model train` resumes from checkpoints for longer runs.
"""
from __future__ import annotations

import dataclasses

from core.config import doc_field
from pipeline.dag.stage import Rejected, Sample, Stage, register

#: model space (training stage) -> (shard record kind, where those records come from). The same
#: stages and kinds as model.train.shards.STAGE_KINDS (a test checks), spelled out here so that
#: loading a workflow does not import torch.
SPACES = {
    "identity": ("identity_sdf", "bodies -> fields (body samples)"),
    "clothing": ("clothing_udf", "patterns -> drape -> canon -> fields (garment samples)"),
    "shape": ("shape_pairs", "bodies or canon -> fields"),
    "skinning": ("skinning", "bodies or canon -> fields"),
    "pose": ("pose", "drape -> pose -> canon -> fields (garment samples with poses)"),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainStageConfig:
    scale: float = doc_field("multiplies every stage's step count of the small config (the budget is steps, so the "
                             "model is a function of its inputs and seed; timeout_s is only a safety net)", 1.0)
    resolution: int = doc_field("marching-cubes grid of the extracted meshes", 128)
    threads: int = doc_field("torch CPU threads (the small networks run best on one)", 1)
    require: tuple[str, ...] = doc_field(
        "model spaces that must have data (identity, clothing, shape, skinning, pose): a missing one rejects the "
        "sample, naming the upstream data it lacks; a space left out is trained if it has data, else skipped",
        tuple(SPACES))

    def __post_init__(self) -> None:
        unknown = [s for s in self.require if s not in SPACES]
        if unknown:
            raise ValueError(f"require: unknown space(s) {unknown}; spaces: {', '.join(SPACES)}")


def check_required(require: tuple[str, ...], kinds: set[str], usable: dict[str, tuple[int, int]]) -> None:
    """Reject unless the dataset has records for every required space.

    kinds: the record kinds in the shard dataset; usable: input slot -> (usable, planned) samples,
    for the message (e.g. 0 of 4 canon samples usable means every garment was lost upstream).
    """
    missing = [s for s in require if SPACES[s][0] not in kinds]
    if not missing:
        return
    lines = [f"{s}: no {SPACES[s][0]} records (they come from {SPACES[s][1]})" for s in missing]
    counts = ", ".join(f"{n} of {total} {slot} samples usable" for slot, (n, total) in usable.items())
    raise Rejected(f"train: no data for required space(s) {', '.join(missing)}: {'; '.join(lines)}; upstream: "
                   f"{counts}; leave a space out of [stages.train] require to train without it",
                   {"missing_spaces": missing})


def reference_meshes(data, bodies, canons, ctx=None) -> dict:
    """Training meshes by the train_small keys: identity/<k> (mean-shape identity body, shell
    faces) and garment/<design> (the design's canonical garment on the mean shape, as made for
    the first of its bodies). ctx: the stage context (its body-model cache setting), or None for
    the default."""
    from core.meshio import read_ply
    from model.train.shards import garment_object
    from pipeline.bodies import artifact as body_files
    from pipeline.canon import artifact as canon_files

    shell = body_files.body_model(ctx).shell_faces
    meshes = {}
    for art in bodies:
        label = body_files.BodyArtifact(art).labels["identity"]
        if label in data.identities and f"identity/{data.identities.index(label)}" not in meshes:
            meshes[f"identity/{data.identities.index(label)}"] = (read_ply(art.file(body_files.IDENTITY_ON_MEAN))[0], shell)
    for art in sorted(canons, key=lambda a: a.sample_id):  # a design's reference: its first body's garment
        design = garment_object(art.sample_id)
        if design in data.garments and f"garment/{design}" not in meshes:
            v, f, _ = read_ply(art.file(canon_files.MEAN_SHAPE))
            meshes[f"garment/{design}"] = (v, f)
    return meshes


@register
class Train(Stage):
    name = "train"
    # 5: on CUDA the batches are drawn from the records held on the GPU (model.train.resident);
    # 4: FiLM folded into per-object weights, analytic SDF/UDF gradients (same math, other rounding);
    # 3: the batch stream restarts at checkpoint steps (resumes are exact); 2: a step budget
    # 6: garments from the offset shell (model.extract.shell), the hole report; 7: its layer scores
    # smoothed; 8: smoothed over a distance, the outward field on a 3 cm grid, 5 valley samples
    code_version = "8"
    Config = TrainStageConfig
    inputs = ("shards", "canon", "bodies")
    allow_missing_inputs = True  # rejected canon samples are simply not in the dataset
    dependencies = ("numpy", "torch", "safetensors")
    uses_gpu = True
    timeout_s = 3600.0  # a safety net only (the demo trains in ~4 minutes on 2 cores); expiry is retryable

    def samples(self, cfg, upstream):
        return [Sample(id="model", inputs={"shards": tuple(upstream["shards"]), "canon": tuple(upstream["canon"]),
                                           "bodies": tuple(upstream["bodies"])})]

    def run(self, cfg: TrainStageConfig, inputs, ctx):
        from model.train.shards import ShardData
        from model.train.small import train_small
        from pipeline.shards.artifact import dataset_path

        shards = [a for a in inputs["shards"] if a.ok]
        if len(shards) != 1:
            raise Rejected(f"train needs one finished shard dataset, got {len(shards)}")
        data = ShardData(dataset_path(shards[0]), seed=ctx.seed)
        check_required(cfg.require, set(data.index.kinds),
                       {slot: (sum(a.ok for a in inputs[slot]), len(ctx.sample.inputs[slot])) for slot in ("canon", "bodies")})
        meshes = reference_meshes(data, [a for a in inputs["bodies"] if a.ok], [a for a in inputs["canon"] if a.ok], ctx)
        summary = train_small(data, ctx.out_dir / "model", device=ctx.device, resolution=cfg.resolution,
                              resume=False, progress=False, threads=cfg.threads, scale=cfg.scale, meshes=meshes,
                              check=ctx.check_time)
        out = {"train_seconds": summary["train_seconds"], "extract_seconds": summary["extract_seconds"],
               "skipped_spaces": sorted(s for s, v in summary["stages"].items() if "skipped" in v)}
        for name, m in summary["meshes"].items():
            for k in ("chamfer", "boundary_loops", "openings", "holes", "largest_hole_cm2", "largest_component",
                      "f_score", "whole"):
                if k in m:
                    out[f"{name}_{k}"] = m[k]
        return out
