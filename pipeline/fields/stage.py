"""Stage `fields`: the training samples of every body and every canonicalised garment, as shard
records (one .npz per record kind, laid out as `core.shards.schema`).

Two sample kinds, so that each object contributes its points once:
  body `<body id>` (one per `bodies` sample):
    identity_sdf.npz  SDF samples of the mean-shape identity body
    skinning.npz      points near the mean body (the canonical frame) with this body's vertex weights
    shape_pairs.npz   mean body <-> aligned body correspondences (+ beta_s)
  garment `<design>__<body>` (one per `canon` sample):
    clothing_udf.npz  UDF samples (+ gradients) of the garment on the mean shape, uniform points
                      over the mean body's box and (udf.body_near_count) points near its skin
    skinning.npz      points on the garment at the mean shape with its transferred weights
    shape_pairs.npz   mean-shape garment <-> garment on its body (+ beta_s)
    pose_<name>.npz   per pose: x^c / x^p / mean-shape / unposed (canon's reverse-LBS drape)
                      points of body and garment, posed UDF queries (+ theta, beta_s, rest_joints)
  labels.json         per file its record kind, labels (identity, shape, garment, pose ids), rows
                      and the UDF clip of clipped kinds
Everything is in the aligned frame of DESIGN.md section 3 (the identity body is at the mean
shape, already aligned). Each record draws from the sample's own rng stream.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from core.config import doc_field
from core.mesh import boundary_loops
from pipeline import ids
from pipeline.dag.stage import Sample, Stage, register

from .artifact import write_record, write_table
from .config import PoseSampleConfig, SdfMix, ShapePairConfig, SignConfig, SkinningSampleConfig, UdfMix

F32 = np.float32


@dataclasses.dataclass(frozen=True, kw_only=True)
class FieldsStageConfig:
    sdf: SdfMix = doc_field("identity SDF sample mix", default_factory=SdfMix)
    sign: SignConfig = doc_field("how SDF signs are decided", default_factory=SignConfig)
    udf: UdfMix = doc_field("clothing UDF sample mix", default_factory=UdfMix)
    shape: ShapePairConfig = doc_field("shape pair counts (body counts for body samples, garment count for "
                                       "garment samples)", default_factory=ShapePairConfig)
    skinning: SkinningSampleConfig = doc_field("skinning sample counts (body counts for body samples, garment "
                                               "count for garment samples)", default_factory=SkinningSampleConfig)
    pose: PoseSampleConfig = doc_field("pose correspondence and posed-UDF query counts",
                                       default_factory=PoseSampleConfig)
    backend: str = doc_field("closest-point backend: auto, warp or igl", "auto")
    points_on_device: bool = doc_field(
        "draw the SDF/UDF query points on the query device (pipeline.fields.device_mix: a counter-based "
        "generator, the same points on CPU and GPU) instead of numpy's: GPU samples then stay on the card "
        "from the points to the finished fields", False)
    gpu: bool = doc_field(
        "in a CUDA run, sample on the GPU worker; false: on the CPU workers, in parallel with the drape and pose "
        "stages that hold the GPU (on a many-core GPU machine the simulation is the bottleneck: fields queued "
        "behind it on the one GPU worker waited for the whole pose stage)", True)


def labels_of(body, garment: str | None = None, pose: str | None = None) -> dict[str, str | None]:
    """Shard labels of a record: its body's (a BodyArtifact) identity and shape, and optionally a
    garment design id and a pose."""
    return {**body.labels, "garment": garment, "pose": pose}


@register
class Fields(Stage):
    name = "fields"
    # 2: every record draws from its own stream (ctx.rng), not one shared by all samples; 3: skinning
    # samples at the mean shape (where the field is evaluated), not on the shaped body and garment,
    # and pose records carry the canonicalised posed drape (schema 3); 4: a garment's record lists
    # its design's openings (the sewn garment's boundary loops: the hole bar of the extraction)
    code_version = "4"
    Config = FieldsStageConfig
    inputs = ("canon", "bodies")
    dependencies = ("numpy", "torch", "warp-lang", "libigl")
    uses_gpu = True

    def resources(self, cfg: FieldsStageConfig, device: str) -> dict[str, float]:
        return super().resources(cfg, device) if cfg.gpu else {}

    def samples(self, cfg, upstream):
        bodies = [Sample(id=b, inputs={"bodies": (b,)}, params={"object": "body"}) for b in upstream["bodies"]]
        garments = [Sample(id=c, inputs={"canon": (c,), "bodies": (ids.split(c)[1],)}, params={"object": "garment"})
                    for c in upstream["canon"]]
        return bodies + garments

    def run(self, cfg: FieldsStageConfig, inputs, ctx):
        import torch

        from pipeline.bodies.artifact import BodyArtifact, body_model, mean_body

        threads = max(1, int(ctx.resources.get("threads", 1)))
        torch.set_num_threads(threads)
        model = body_model(ctx)
        body_art = BodyArtifact(inputs["bodies"][0])
        body, beta_s, beta_i = body_art.rest(model), body_art.beta_s(model.shape_labels), body_art.beta_i
        mean = mean_body(model)
        query = {"device": ctx.device, "backend": cfg.backend, "threads": threads}
        table: dict[str, dict] = {}
        if ctx.sample.params["object"] == "body":
            self._body(cfg, ctx, model, body, beta_s, beta_i, body_art, mean, query, table)
        else:
            self._garment(cfg, ctx, inputs["canon"][0], beta_s, body_art, mean, query, table)
        write_table(ctx.out_dir, table)
        return {"records": len(table), "rows": int(sum(e["rows"] for e in table.values()))}

    @staticmethod
    def _body(cfg, ctx, model, body, beta_s, beta_i, body_art, mean, query, table) -> None:
        import torch

        from pipeline.canon import alignment_to_mean

        from .samples import identity_sdf_samples, shape_pairs, skinning_samples

        labels = labels_of(body_art)
        from model.body.threads import one_torch_thread

        with torch.no_grad(), one_torch_thread():  # the identity at the mean shape (the identity network's object)
            ident = model.rest(np.full((1, len(beta_s)), 0.5), beta_i[None]).rest_vertices[0].double().cpu().numpy()
        sdf = identity_sdf_samples(ident, body.faces, ctx.rng("identity_sdf"), cfg.sdf, sign=cfg.sign,
                                   on_device=cfg.points_on_device, **query)
        write_record(ctx.out_dir, "identity_sdf", "identity_sdf", sdf, labels, table)
        aligned = alignment_to_mean(body.joints, mean.joints).points(body.vertices)
        # The skinning field is evaluated at canonical (mean-shape) points (FourSpaceModel.deform:
        # weights of x_d), so it is sampled there: on the mean body, with the body's vertex
        # weights (Anny's weights are per vertex, the same for every shape).
        skin = skinning_samples(mean.vertices, mean.faces, body.weights, ctx.rng("skinning"),
                                dataclasses.replace(cfg.skinning, garment_count=0), **query)
        write_record(ctx.out_dir, "skinning", "skinning", skin, labels, table)
        pairs = shape_pairs(mean.vertices, aligned, body.faces, ctx.rng("shape_pairs"), cfg.shape)
        write_record(ctx.out_dir, "shape_pairs", "shape_pairs", {**pairs, "beta_s": beta_s.astype(F32)}, labels, table)

    @staticmethod
    def _garment(cfg, ctx, canon_artifact, beta_s, body_art, mean, query, table) -> None:
        from .samples import clothing_udf_samples, pose_samples, shape_pairs, skinning_samples

        design = ids.split(ctx.sample.id)[0]
        labels = labels_of(body_art, garment=design)
        from pipeline.canon.artifact import read_canon

        c = read_canon(canon_artifact)
        gf = c["faces"].astype(np.int64)
        bf = mean.faces
        udf = clothing_udf_samples(c["mean_garment"], gf, ctx.rng("clothing_udf"), cfg.udf,
                                   body=(mean.vertices, bf), on_device=cfg.points_on_device, **query)
        write_record(ctx.out_dir, "clothing_udf", "clothing_udf", udf, labels, table, clip=cfg.udf.clip,
                     openings=boundary_loops(gf))
        pair_cfg = dataclasses.replace(cfg.shape, body_surface_count=0, body_near_count=0)
        pairs = shape_pairs(mean.vertices, c["body"], bf, ctx.rng("shape_pairs"), pair_cfg,
                            garment_mean=c["mean_garment"], garment_shaped=c["garment"], garment_faces=gf)
        write_record(ctx.out_dir, "shape_pairs", "shape_pairs", {**pairs, "beta_s": beta_s.astype(F32)}, labels, table)
        # Body counts 0: only garment points, with their transferred weights (the body's own
        # record has the body).
        skin_cfg = dataclasses.replace(cfg.skinning, surface_count=0, near_counts=(), near_sigmas=())
        skin = skinning_samples(mean.vertices, bf, mean.weights, ctx.rng("skinning"), skin_cfg,
                                garment_vertices=c["mean_garment"], garment_faces=gf, garment_weights=c["weights"],
                                **query)  # on the garment at the mean shape, where the field is evaluated
        write_record(ctx.out_dir, "skinning", "skinning", skin, labels, table)
        for p, name in enumerate(c["poses"].tolist()):
            rec = pose_samples(c["body"], c["posed_body"][p], bf, ctx.rng(f"pose_{name}"), cfg.pose,
                               garment_canonical=c["garment"], garment_posed=c["posed"][p], garment_faces=gf,
                               mean_body=mean.vertices, garment_mean=c["mean_garment"],
                               garment_unposed=c["canonical"][p], on_device=cfg.points_on_device, **query)
            rec.update(theta=c["theta"][p].astype(F32), beta_s=beta_s.astype(F32),
                       rest_joints=c["rest_joints"].astype(F32))
            write_record(ctx.out_dir, f"pose_{name}", "pose", rec, {**labels, "pose": name}, table,
                         clip=cfg.pose.query_mix.clip)
