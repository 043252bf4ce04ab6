"""Stage `bodies`: per body the canonical mesh, the mean-shape identity mesh, joints, skinning
weights, alignment to the mean body, measurements and a front/side preview.

Files per sample (metres, Z up, -Y forward, canonical A-pose):
  canonical.ply               rest mesh at (identity, shape), Anny topology (13,718 vertices)
  mean_shape_identity.ply     the same identity on the mean shape (all phenotypes 0.5)
  joints.npy                  (J, 3) float32 rest joints of POSE_JOINTS
  skin_weights.npy            (V, J) float32 per-vertex weights over POSE_JOINTS
  measurements.json           metres, see model.body.measure
  body.json                   beta_s / beta_i by label, ids, joint names, alignment r, t
  preview.png                 front | side render
"""
from __future__ import annotations

import dataclasses

from core.config import doc_field
from pipeline.dag.stage import Sample, Stage, register

from . import artifact as files
from .artifact import body_model
from .sampling import BodySampling, draw_parameters, plan_bodies


@dataclasses.dataclass(frozen=True, kw_only=True)
class BodiesConfig(BodySampling):
    preview: bool = doc_field("write preview.png (front and side)", True)


@register
class Bodies(Stage):
    name = "bodies"
    code_version = "3"  # 2: adult height range 0.25-0.6; 3: waist height and crotch length measured
    Config = BodiesConfig
    dependencies = ("numpy", "torch", "anny")

    def samples(self, cfg: BodiesConfig, upstream) -> list[Sample]:
        return plan_bodies(cfg)

    def run(self, cfg: BodiesConfig, inputs, ctx):
        import torch

        from model.body import preview

        from .build import build_body

        # One thread: a parallel reduction's order would make the body's last bits (and every
        # chaotic cloth simulation on it) depend on how many threads the worker has.
        torch.set_num_threads(1)
        model = body_model(ctx, ctx.device)
        beta_s, beta_i = draw_parameters(cfg, ctx.sample.params, ctx.rng(), ctx.shared_rng)
        body = build_body(model, beta_s, beta_i)
        files.write_body(ctx.out_dir, body, ctx.sample.params["identity_id"], ctx.sample.params["shape_id"])
        if cfg.preview:
            preview.render_front_side_png(body.vertices, body.shell_faces, ctx.out_dir / files.PREVIEW)
        m = body.measurements
        return {"height_m": m["height"], "waist_m": m["waist"],
                "alignment_rms_m": round(body.alignment["landmark_rms_m"], 6)}
