"""Model: a trained four-space model folder; generate, interpolate or swap codes into meshes
(`nabc model generate | interpolate | edit`), imported as .ply objects."""
from __future__ import annotations

import glob
import json
import os

import bpy

from . import scene_io
from .command import NabcCommand, QuickOperator, job_folder, parse_json_output, run_quick
from .props import PHENOTYPES, SPACES
from .runner import NabcError

_MODEL_FILES = ("model.json", "model.safetensors")


def load_model_info(context) -> dict:
    """Check the model folder and keep its code names (from model.json) for the sample choices.
    An empty Model field means the project's shipped checkpoint (`nabc model default` names it)."""
    m = context.scene.neural_abc.model
    if m.model_dir:
        folder = os.path.abspath(bpy.path.abspath(m.model_dir))
    else:
        folder = parse_json_output(run_quick(context, ["model", "default"], "Find the shipped model"),
                                   "the default model")["folder"]
    missing = [f for f in _MODEL_FILES if not os.path.isfile(os.path.join(folder, f))]
    if missing:
        raise NabcError(f"'{folder}' is not a trained model folder: it lacks {', '.join(missing)}")
    doc = scene_io.read_json(os.path.join(folder, "model.json"), "model description")
    info = {"folder": folder, "format": doc.get("format", ""), "identities": list(doc.get("identities", [])),
            "garments": list(doc.get("garments", []))}
    m.model_info = json.dumps(info)
    return info


class NABC_OT_model_load(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.model_load"
    bl_label = "Load Model"
    bl_description = "Check a trained model folder and list its identities and garments"

    def act(self, context) -> str:
        info = load_model_info(context)
        return f"Model: {len(info['identities'])} identities, {len(info['garments'])} garments"


def _sample(text: str, which: str, choices: dict) -> str:
    if text.strip():
        try:
            json.loads(text)
        except json.JSONDecodeError as exc:
            raise NabcError(f"Sample {which} JSON is not JSON: {exc}") from None
        return text.strip()
    return json.dumps({k: v for k, v in choices.items() if v not in (None, "")})


class NABC_OT_model_run(NabcCommand, bpy.types.Operator):
    bl_idname = "neural_abc.model_run"
    bl_label = "Run Model"
    bl_description = "Generate, interpolate or swap codes with the model; the meshes come in as objects"

    def prepare(self, context):
        m = context.scene.neural_abc.model
        info = load_model_info(context)  # cheap, and the folder may have changed since it was loaded
        body = context.scene.neural_abc.body
        shape = {k: round(getattr(body, k), 6) for k in PHENOTYPES} if m.shape_from_body else None
        a = _sample(m.json_a, "A", {"identity": m.identity_a, "garment": m.garment_a, "shape": shape,
                                    "pose": m.pose_a.strip()})
        b = _sample(m.json_b, "B", {"identity": m.identity_b, "garment": m.garment_b})
        work = job_folder(context, m.mode.lower())
        common = ["--resolution", str(m.resolution), "--seed", str(m.seed)]
        if m.mode == "GENERATE":
            args = ["generate", info["folder"], work, "--sample", a, "--count", str(m.count)]
        elif m.mode == "INTERPOLATE":
            args = ["interpolate", info["folder"], work, "--space", m.space, "--a", a, "--b", b,
                    "--steps", str(m.steps)]
        else:
            spaces = [s for s in SPACES if getattr(m, f"swap_{s}")]
            if not spaces:
                raise NabcError("tick at least one space to swap")
            args = ["edit", info["folder"], work, "--a", a, "--b", b]
            for s in spaces:
                args += ["--swap", s]
        return ["model", *args, *common], work

    def finish(self, context, work, job):
        m = context.scene.neural_abc.model
        paths = sorted(glob.glob(os.path.join(work, "*.ply")))
        if not paths:
            raise NabcError(f"the model wrote no meshes in {work}")
        coll = scene_io.new_collection(context, f"NABC {m.mode.title()}")
        stems = sorted({os.path.basename(p).rsplit("_", 1)[0] for p in paths})
        objects = []
        for path in paths:
            stem = os.path.basename(path).rsplit("_", 1)[0]
            obj = scene_io.import_ply(context, path, coll)
            obj.name = os.path.splitext(os.path.basename(path))[0]
            obj.location.x = stems.index(stem) * m.spacing
            objects.append(obj)
        scene_io.select_only(context, objects, active=objects[0])
        return f"Model {m.mode.lower()}: {len(stems)} samples, {len(objects)} meshes in '{coll.name}'"


classes = (NABC_OT_model_load, NABC_OT_model_run)
