"""Stage `rig`: each canonicalised sample (a garment on a body) as a rigged Blender scene, exported
and checked.

Files per sample (the body's own frame, as `bodies` stores it, not canon's aligned one; metres):
  rig.glb     glTF 2.0: the body and the garment skinned to one armature of the pose joints, the
              sample's poses as one animation (rest at frame 0, pose k at frame k + 1); Y up
  rig.fbx     the same for FBX tools (Z up, metres)
  rig.blend   the Blender scene
  rig.png     front | side at the last pose (Workbench)
  rig.json    the export check: per pose the largest vertex distance between the .glb posed with
              its own skin (read by core.gltf, not Blender) and our LBS, and the gate
  rig.npz     the rig as arrays (pipeline.blender.rig_data.Rig): `nabc blender animate` re-poses it
A sample whose .glb misses our LBS by more than `tolerance_m` at any vertex of any pose is rejected
with the figures. Runs in a fresh process per sample (bpy state is global) under the `blender`
worker resource.
"""
from __future__ import annotations

import dataclasses
import json

from core.config import doc_field
from pipeline import ids
from pipeline.dag.stage import Rejected, Sample, Stage, register

GLB, FBX, BLEND, PICTURE, CHECK, RIG = "rig.glb", "rig.fbx", "rig.blend", "rig.png", "rig.json", "rig.npz"
_FORMATS = ("glb", "fbx", "blend")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RigStageConfig:
    formats: tuple[str, ...] = doc_field("exports per sample: any of glb, fbx, blend (glb is always written: "
                                         "the check reads it)", _FORMATS)
    fps: float = doc_field("frame rate of the poses' action (one pose per frame)", 24.0)
    tolerance_m: float = doc_field("largest allowed distance (m) of a re-imported .glb vertex from our LBS", 1e-3)
    picture: bool = doc_field("write rig.png", True)
    picture_size: int = doc_field("pixels per view of rig.png", 384)
    name_by_sample: bool = doc_field("objects named after the sample (<id>_armature), else body_armature", True)

    def __post_init__(self) -> None:
        bad = [f for f in self.formats if f not in _FORMATS]
        if bad:
            raise ValueError(f"formats: unknown {bad}; choose from {list(_FORMATS)}")
        if not self.tolerance_m > 0 or not self.fps > 0 or self.picture_size < 16:
            raise ValueError("need tolerance_m > 0, fps > 0 and picture_size >= 16")


@register
class Rigging(Stage):
    name = "rig"
    code_version = "2"  # 2: rig.npz
    Config = RigStageConfig
    inputs = ("canon", "bodies")
    isolate = True  # bpy is one global scene per process; a crash ends one sample
    timeout_s = 900.0  # safety net only: ~100x a quiet rig of a demo sample (about 8 s)
    dependencies = ("numpy", "torch", "bpy")

    def samples(self, cfg, upstream):
        return [Sample(id=p, inputs={"canon": (p,), "bodies": (ids.split(p)[1],)}) for p in upstream["canon"]]

    def resources(self, cfg, device):
        return {"blender": 1}

    def run(self, cfg: RigStageConfig, inputs, ctx):
        from pipeline.bodies.artifact import BodyArtifact
        from pipeline.canon.artifact import read_canon

        from .check import check_glb
        from .rig_data import Rig
        from .rigged import write_rigged

        body = BodyArtifact(inputs["bodies"][0])
        _, faces = body.mesh()
        rig = Rig.from_canon(read_canon(inputs["canon"][0]), faces, body.skin_weights(), body.meta["alignment"],
                             name=ctx.sample.id if cfg.name_by_sample else "body", fps=cfg.fps)
        formats = ("glb",) + tuple(f for f in cfg.formats if f != "glb")
        paths = write_rigged(rig, ctx.out_dir, "rig", formats, picture=cfg.picture, picture_size=cfg.picture_size)
        check = check_glb(paths["glb"], rig, cfg.tolerance_m)
        (ctx.out_dir / CHECK).write_text(json.dumps(check, indent=1, sort_keys=True) + "\n")
        rig.save(ctx.out_dir / RIG)
        metrics = {"poses": rig.n_poses, "glb_max_error_m": check["max_error_m"],
                   **{f"{f}_bytes": paths[f].stat().st_size for f in formats}}
        if not check["ok"]:
            raise Rejected(check["reason"], metrics)
        return metrics
