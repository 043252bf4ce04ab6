"""Stage `canon`: each posed drape back to the canonical pose, aligned to the mean body and
transferred to the mean shape (`canonicalise_sample`).

Files per sample (one per `pose` sample = one garment on one body; metres, the aligned frame
v' = r^T (v - t) of DESIGN.md section 3 unless said otherwise):
  canon.npz        faces (F, 3) int32 of the garment; weights (N, J) its skinning weights;
                   garment (N, 3) the rest drape; mean_garment (N, 3) the same on the mean shape;
                   body (V, 3) the rest body; rest_joints (J, 3); poses (P,) names;
                   posed (P, N, 3) / posed_body (P, V, 3) the simulated poses; theta (P, J, 3)
                   the poses' axis-angles in the aligned frame (r^T theta_j: the same motion);
                   canonical (P, N, 3) each posed garment unposed by reverse LBS;
                   binding_face (N,), binding_bary (N, 3), binding_offset (N, 3): the garment's
                   binding to its body's surface (the shape correspondence). float32 unless said.
  mean_shape.ply   the garment on the mean body
  canon.json       per pose the round trip, flipped triangles and edge distortion; weights,
                   alignment and shape-transfer figures
  mean_shape.png   front | back of the garment on the mean body
A sample whose canonicalisation fails the gate (`CanonConfig`) is rejected with its figures.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from core.config import doc_field
from pipeline import ids
from pipeline.dag.stage import Rejected, Sample, Stage, register
from pipeline.patterns.artifact import panel_frames

from . import artifact as files
from .config import CanonConfig


@dataclasses.dataclass(frozen=True, kw_only=True)
class CanonStageConfig:
    canon: CanonConfig = doc_field("weight transfer, shape transfer and the quality gate",
                                   default_factory=CanonConfig)
    backend: str = doc_field("closest-point backend: auto, warp or igl", "auto")
    part_mask: bool = doc_field("limb panels (sleeves, legs) may follow their limb's joints only", True)
    torso_skips_legs: bool = doc_field("vertices only on torso panels (tops, skirts, dresses) follow the pelvis "
                                       "instead of the leg joints (weights.lift_leg_weights)", True)
    preview: bool = doc_field("write mean_shape.png", True)


def vertex_part_mask(frames: list[str], cloth, joint_names) -> np.ndarray:
    """(N, J) bool joints each vertex of a draped garment may follow, from its panels' placement
    frames (`frames`, cloth.panel_names order; a sleeve follows its arm's chain only; see
    weights.part_mask)."""
    from .weights import part_mask

    # A vertex may follow what any panel it belongs to may: seam vertices shared by a sleeve and
    # the torso get the union (the draped mesh is welded, so seams are shared vertices).
    faces = np.asarray(cloth.faces, np.int64)
    per_face = part_mask(frames, np.asarray(cloth.face_panel, np.int64), joint_names)
    mask = np.zeros((len(cloth.vertices), len(joint_names)), bool)
    for k in range(3):
        np.logical_or.at(mask, faces[:, k], per_face)
    return mask


def torso_only_vertices(frames: list[str], cloth) -> np.ndarray:
    """(N,) bool vertices of a draped garment that belong to torso-frame panels only (not to a
    sleeve or trouser-leg panel), from its panels' placement frames (cloth.panel_names order)."""
    torso_panel = np.array([f == "torso" for f in frames], bool)
    faces = np.asarray(cloth.faces, np.int64)
    out = np.ones(len(cloth.vertices), bool)
    for k in range(3):
        np.logical_and.at(out, faces[:, k], torso_panel[np.asarray(cloth.face_panel, np.int64)])
    return out


@register
class Canon(Stage):
    name = "canon"
    code_version = "2"
    Config = CanonStageConfig
    inputs = ("pose", "drape", "patterns", "bodies")
    dependencies = ("numpy", "scipy", "torch", "libigl", "warp-lang")

    def samples(self, cfg, upstream):
        return [Sample(id=p, inputs={"pose": (p,), "drape": (p,), "patterns": (p,), "bodies": (ids.split(p)[1],)})
                for p in upstream["pose"]]

    def run(self, cfg: CanonStageConfig, inputs, ctx):
        import torch

        from model.body.threads import one_torch_thread
        from pipeline.bodies.artifact import BodyArtifact, body_model, mean_body
        from pipeline.sim.artifact import ok_poses, read_garment, read_poses

        from .sample import Garment, canonicalise_sample

        torch.set_num_threads(max(1, int(ctx.resources.get("threads", 1))))
        model = body_model(ctx)
        body_art = BodyArtifact(inputs["bodies"][0])
        body, beta_s, beta_i = body_art.rest(model), body_art.beta_s(model.shape_labels), body_art.beta_i
        mean = mean_body(model)
        cloth = read_garment(inputs["drape"][0])
        names = ok_poses(inputs["pose"][0])
        frames = read_poses(inputs["pose"][0], names)
        theta, posed, posed_body = frames["theta"], frames["garment_vertices"], frames["body_vertices"]
        with torch.no_grad(), one_torch_thread():  # the bodies' bytes must not depend on the threads
            out = model.forward(beta_s[None], beta_i[None], theta)
        transforms = out.transforms.double().cpu().numpy()
        # The stored posed body must be the body model at theta: else the transforms below
        # would unpose the garment against a different body.
        body_err = float(np.abs(out.vertices.double().cpu().numpy() - posed_body).max())
        if body_err > 1e-3:
            raise Rejected(f"stored posed bodies differ from the body model at theta by {body_err:.2e} m",
                           {"posed_body_error_m": body_err})
        garment = Garment(vertices=np.asarray(cloth.vertices, np.float64), faces=np.asarray(cloth.faces, np.int64))
        frames = panel_frames(inputs["patterns"][0], cloth.panel_names)  # pattern.json, read once
        allowed = vertex_part_mask(frames, cloth, model.joint_names) if cfg.part_mask else None
        no_legs = torso_only_vertices(frames, cloth) if cfg.torso_skips_legs else None
        res = canonicalise_sample(body, garment, posed, transforms, mean, cfg.canon, allowed=allowed,
                                  no_legs=no_legs, joint_names=tuple(model.joint_names), backend=cfg.backend)
        summary = json.loads(json.dumps({**res.summary(), "poses": {n: m.to_dict() for n, m in zip(names, res.metrics)},
                                         "posed_body_error_m": body_err}, default=float))
        if res.failures:
            raise Rejected("; ".join(res.failures), summary)
        files.write_canon(ctx.out_dir, res, garment.faces, body.joints, names, theta, posed, posed_body, summary)
        if cfg.preview:
            from pipeline.sim import write_drape_png

            write_drape_png(ctx.out_dir / files.PREVIEW, mean.vertices, mean.faces, res.mean_shape.vertices,
                            garment.faces)
        worst = summary["worst_pose"]
        return {"poses": len(names), "round_trip_max_m": worst.get("round_trip_max", 0.0),
                "flipped": worst.get("flipped_vs_rest", 0), "alignment_rms_m": summary["alignment_rms_m"],
                **{f"mean_shape_{k}": v for k, v in summary["mean_shape"].items()}}
