"""`nabc blender dress`: one garment on one body through the project's own pipeline, as a one-sample
workflow (bodies, patterns, drape, pose, canon, rig): the same stages, gates and store as the main
job, so a run resumes where it stopped and its result is a function of its inputs.

    result = dress_sample(out, body_json, garment_json, poses=("walk",), edge_length=0.02)
    # out/workflow.toml (rerun it with `nabc data run`), out/store/, out/dressed.glb, out/dressed.png
"""
from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path


class DressError(ValueError):
    """Inputs the pipeline cannot start from (a bad body.json or garment.json)."""


def workflow_text(root: Path, body: dict, garment: dict, poses: tuple[str, ...], edge_length: float) -> str:
    """The one-sample workflow as TOML."""
    if "shape" not in body:
        raise DressError("body.json: no 'shape' table; make the body with `nabc blender body`")
    lines = ["# Written by `nabc blender dress`: one garment on one body (rerun with `nabc data run`).",
             "[run]", 'name = "blender_dress"', f"root = {_toml(str(root))}", "seed = 0", 'device = "cpu"', "",
             "[stages.bodies]", 'mode = "explicit"', "[[stages.bodies.bodies]]",
             f"shape = {_toml(body['shape'])}", f"identity = {_toml(body.get('identity', {}))}", "",
             "[stages.patterns]", "count = 0", f"edge_length = {_toml(float(edge_length))}"]
    if garment.get("source") == "program":
        lines.append(f"designs = [{_toml(garment['design'])}]")
    elif garment.get("source") == "file":
        lines.append(f"garmentcode = [{_toml(str(garment['file']))}]")
    else:
        raise DressError("garment.json: 'source' must be 'program' or 'file'; make it with `nabc blender garment`")
    lines += ["", "[stages.drape]", "", "[stages.pose]", f"poses = {_toml(list(poses))}", "", "[stages.canon]", "",
              "[stages.rig]", 'formats = ["glb"]', "name_by_sample = false", ""]
    return "\n".join(lines)


def _toml(value) -> str:
    """A TOML value of JSON-like data (strings, numbers, booleans, lists, tables as inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml(v)}" for k, v in value.items()) + "}"
    raise DressError(f"cannot write {value!r} into a workflow file")


def dress_sample(out: Path, body: dict, garment: dict, poses: tuple[str, ...], edge_length: float,
                 workers: int = 1, progress: Callable[[int, int, str, str], None] | None = None) -> dict:
    """Run the one-sample workflow in out/ (resuming), copy the rig's .glb and picture to
    out/dressed.glb and out/dressed.png; returns {"ok", "reason", "workflow", "stages", ...}."""
    from pipeline.dag import RunOptions, WorkflowError, load_workflow, run_workflow
    from pipeline.dag.report import stage_outputs

    from .stage import CHECK, GLB, PICTURE

    path = out / "workflow.toml"
    path.write_text(workflow_text(out / "store", body, garment, poses, edge_length))
    try:
        wf = load_workflow(path)
    except WorkflowError as exc:
        raise DressError(str(exc)) from None
    hook = None if progress is None else (lambda res, done, total: progress(done, total, res.stage, res.status))
    report = run_workflow(wf, RunOptions(workers=workers, progress=False, on_result=hook))
    stages = {s: {k: row[k] for k in ("ok", "cached", "rejected", "failed")} for s, row in report["stages"].items()}
    result = {"ok": False, "workflow": str(path), "stages": stages, "problems": report["problems"]}
    rigs = stage_outputs(wf, "rig")
    if not rigs:
        causes = [p for p in report["problems"] if p["status"] != "skipped"] or report["problems"]
        why = "; ".join(f"{p['stage']}: {p['reason']}" for p in causes) or "; ".join(report["errors"])
        return {**result, "reason": f"the drape pipeline produced no rigged result ({why or 'no reason recorded'})"}
    art = rigs[0]
    shutil.copyfile(art.file(GLB), out / "dressed.glb")
    if (art.path / PICTURE).exists():
        shutil.copyfile(art.path / PICTURE, out / "dressed.png")
    return {**result, "ok": True, "reason": "", "glb": str(out / "dressed.glb"), "rig": str(art.path),
            "check": json.loads(art.file(CHECK).read_text())}
