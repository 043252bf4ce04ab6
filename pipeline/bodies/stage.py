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
import json

import numpy as np

from core.config import doc_field
from core.meshio import write_ply
from model.body import spaces
from pipeline.dag.stage import Sample, Stage, register

from . import artifact as files
from .artifact import body_model
from .sampling import BodySampling, draw_parameters, plan_bodies


@dataclasses.dataclass(frozen=True, kw_only=True)
class BodiesConfig(BodySampling):
    preview: bool = doc_field("write preview.png (front and side)", True)


def _json(path, data) -> None:
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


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

        from model.body import align, measure, preview

        # One thread: a parallel reduction's order would make the body's last bits (and every
        # chaotic cloth simulation on it) depend on how many threads the worker has.
        torch.set_num_threads(1)
        model = body_model(ctx, ctx.device)
        beta_s, beta_i = draw_parameters(cfg, ctx.sample.params, ctx.rng(), ctx.shared_rng)
        mean_s = np.full((1, len(spaces.SHAPE_LABELS)), spaces.MEAN_SHAPE_VALUE)
        with torch.no_grad():
            out = model.rest(np.stack([beta_s, mean_s[0], mean_s[0]]), np.stack([beta_i, beta_i, 0 * beta_i]))
        verts = out.vertices.double().cpu().numpy()
        joints = out.rest_joints.double().cpu().numpy()
        body_v, identity_v, mean_j = verts[0], verts[1], joints[2]
        faces = model.faces
        write_ply(ctx.out_dir / files.CANONICAL, body_v, faces)
        write_ply(ctx.out_dir / files.IDENTITY_ON_MEAN, identity_v, faces)
        np.save(ctx.out_dir / files.JOINTS, joints[0].astype(np.float32))
        np.save(ctx.out_dir / files.SKIN_WEIGHTS, model.skin_weights.cpu().numpy().astype(np.float32))
        m = measure.measure(body_v, faces, joints[0])
        m = {k: round(float(v), 6) for k, v in m.items()}
        _json(ctx.out_dir / files.MEASUREMENTS, m)
        al = align.align_to_mean(joints[0], mean_j)
        err = float(align.landmark_error(al, mean_j))
        _json(ctx.out_dir / files.META, {
            "beta_s": {k: float(v) for k, v in zip(spaces.SHAPE_LABELS, beta_s)},
            "beta_i": [float(v) for v in beta_i], "identity_labels": list(spaces.IDENTITY_LABELS),
            "identity_id": ctx.sample.params["identity_id"], "shape_id": ctx.sample.params["shape_id"],
            "joint_names": list(spaces.POSE_JOINTS),
            "alignment": {"r": al.r.tolist(), "t": al.t.tolist(), "landmark_rms_m": err},
            "n_vertices": int(len(body_v)), "n_faces": int(len(faces))})
        if cfg.preview:
            preview.render_front_side_png(body_v, model.shell_faces, ctx.out_dir / files.PREVIEW)
        return {"height_m": m["height"], "waist_m": m["waist"], "alignment_rms_m": round(err, 6)}
