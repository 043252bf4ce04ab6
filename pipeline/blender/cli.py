"""`nabc blender ...`: the project's side of the Blender add-on (and a scriptable way to make rigged
bodies and dressed samples). Each command reads and writes files in a folder; the add-on runs it in
a subprocess and imports what it wrote. Errors are one line `error: <reason>` on stderr, exit 2
(bad input) or 1 (the work failed).

    nabc blender programs | poses                       JSON of the garment programs / named poses
    nabc blender body OUT [--gender F ...]              OUT/body.glb, body.json, body.png, rig.npz
    nabc blender garment OUT --body B (--program P [--design JSON] | --pattern FILE)
                                                        OUT/garment.json, pattern.json, pattern.png
    nabc blender dress OUT --body B --garment G         the drape pipeline on one sample: OUT/dressed.glb,
                                                        dressed.png, result.json; progress lines on stdout
    nabc blender pose OUT (--pose NAME | --bvh FILE)    OUT/pose.json (world-aligned axis-angles per joint)
    nabc blender animate RIG.npz OUT (--pose ... | --bvh FILE)   a rig sample with another motion, checked
    nabc blender build-addon [--out DIR]                the installable extension .zip
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False,
                  help="Blender: rigged bodies, garments, drapes and poses as files for the add-on.")

OutArg = Annotated[Path, typer.Argument(help="output folder (created)")]
BodyOpt = Annotated[Path, typer.Option("--body", help="body.json written by `nabc blender body`")]


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _out(folder: Path) -> Path:
    folder = folder.resolve()
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _write_json(path: Path, data) -> None:
    from core.files import write_json_atomic

    write_json_atomic(path, data)


def _read_json(path: Path, what: str) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        _fail(f"{path}: cannot read the {what}: {exc}")


@app.command("programs")
def programs() -> None:
    """Print the garment programs and their design fields as JSON: {program: {field: {default, lo, hi |
    choices, doc}}}."""
    from pipeline.patterns.programs import GARMENTS

    out = {}
    for name, (cls, _) in GARMENTS.items():
        fields = {}
        for field, d in cls.describe().items():
            entry = {"default": d["default"], "doc": d.get("doc", "")}
            if "range" in d:
                entry["lo"], entry["hi"] = d["range"]
            if "choices" in d:
                entry["choices"] = list(d["choices"])
            fields[field] = entry
        out[name] = fields
    typer.echo(json.dumps(out, indent=1))


@app.command("poses")
def poses() -> None:
    """Print the named poses as a JSON list."""
    from model.body.poses import POSE_NAMES

    typer.echo(json.dumps(list(POSE_NAMES)))


def _identity(spec: str) -> dict[str, float]:
    from model.body import spaces

    out = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        label, _, value = item.partition("=")
        if label not in spaces.IDENTITY_LABELS:
            _fail(f"--identity: unknown label {label!r}; labels: {list(spaces.IDENTITY_LABELS)}")
        try:
            out[label] = float(value)
        except ValueError:
            _fail(f"--identity: {item!r} is not label=number")
    return out


Phenotype = Annotated[float, typer.Option(min=0.0, max=1.0, help="phenotype in [0, 1]")]


@app.command("body")
def body(out: OutArg, gender: Phenotype = 0.5, age: Phenotype = 0.5, muscle: Phenotype = 0.5,
         weight: Phenotype = 0.5, height: Phenotype = 0.5, proportions: Phenotype = 0.5,
         identity: Annotated[str, typer.Option(help="identity values 'label=value,...' in [-1, 1]")] = "",
         picture: Annotated[bool, typer.Option(help="write body.png")] = True) -> None:
    """A rigged body at rest: OUT/body.glb (armature `body_armature`, mesh `body`), body.json, body.png
    and rig.npz (for `animate`)."""
    from .bodies_io import body_params, built_body

    out = _out(out)
    params = body_params({"gender": gender, "age": age, "muscle": muscle, "weight": weight, "height": height,
                          "proportions": proportions}, _identity(identity))
    try:
        built = built_body(params)
    except ValueError as exc:
        _fail(str(exc))
    from .rig_data import Rig
    from .rigged import write_rigged

    rig = Rig.from_body(built.vertices, built.faces, built.skin_weights, built.joints)
    write_rigged(rig, out, "body", ("glb",), picture=picture)
    rig.save(out / "rig.npz")
    _write_json(out / "body.json", {**params, "measurements": built.measurements})
    typer.echo(str(out / "body.glb"))


@app.command("garment")
def garment(out: OutArg, body_json: BodyOpt,
            program: Annotated[str | None, typer.Option(help="garment program, e.g. tshirt (see `programs`)")] = None,
            design: Annotated[str, typer.Option(help="design fields as JSON, e.g. '{\"sleeve_length\": 0.4}'")] = "{}",
            pattern: Annotated[Path | None, typer.Option(help="a GarmentCode or our pattern JSON file")] = None) -> None:
    """A sewing pattern made to the body's measurements (or read from a file): OUT/garment.json,
    pattern.json and pattern.png."""
    from .garments_io import GarmentError, make_garment

    if (program is None) == (pattern is None):
        _fail("give exactly one of --program or --pattern")
    out = _out(out)
    try:
        design_dict = json.loads(design)
    except json.JSONDecodeError as exc:
        _fail(f"--design: not JSON: {exc}")
    try:
        info = make_garment(out, _read_json(body_json, "body"), program, design_dict, pattern)
    except GarmentError as exc:
        _fail(str(exc))
    _write_json(out / "garment.json", info)
    typer.echo(str(out / "pattern.png"))


@app.command("dress")
def dress(out: OutArg, body_json: BodyOpt,
          garment_json: Annotated[Path, typer.Option("--garment", help="garment.json of `nabc blender garment`")],
          pose: Annotated[list[str] | None, typer.Option(help="named pose for the action (repeatable)")] = None,
          edge_length: Annotated[float, typer.Option(help="cloth mesh edge length (m)")] = 0.015,
          workers: Annotated[int, typer.Option(help="worker processes")] = 1) -> None:
    """Drape the garment on the body with the project's pipeline (bodies, patterns, drape, pose,
    canon, rig: the main job's stages and gates), resumable: OUT/dressed.glb, dressed.png,
    result.json. Prints `progress <done> <total> <stage> <status>` lines."""
    from .dress import DressError, dress_sample

    out = _out(out)

    def progress(done: int, total: int, stage: str, status: str) -> None:
        print(f"progress {done} {total} {stage} {status}", flush=True)

    try:
        result = dress_sample(out, _read_json(body_json, "body"), _read_json(garment_json, "garment"),
                              tuple(pose or ("walk",)), edge_length, workers, progress)
    except DressError as exc:
        _fail(str(exc))
    _write_json(out / "result.json", result)
    if not result["ok"]:
        _fail(result["reason"], 1)
    typer.echo(str(out / "dressed.glb"))


@app.command("pose")
def pose(out: OutArg,
         name: Annotated[str | None, typer.Option("--pose", help="a named pose (see `poses`)")] = None,
         bvh: Annotated[Path | None, typer.Option(help="a BVH clip (CMU / Mixamo joint names), retargeted")] = None,
         fps: Annotated[float | None, typer.Option(help="resample the clip to this frame rate")] = None,
         ground: Annotated[bool, typer.Option(help="put the lowest foot on the ground in every frame")] = False) -> None:
    """OUT/pose.json: {joint_names, fps, frames: [{theta: (J, 3) world-aligned axis-angles relative to the
    parent (rad), transl: (3,) root translation (m)}]} (model.body.lbs's convention)."""
    from .poses_io import PoseError, pose_frames

    if (name is None) == (bvh is None):
        _fail("give exactly one of --pose or --bvh")
    out = _out(out)
    try:
        data = pose_frames(name, bvh, fps, ground)
    except PoseError as exc:
        _fail(str(exc))
    _write_json(out / "pose.json", data)
    typer.echo(str(out / "pose.json"))


@app.command("animate")
def animate(rig_file: Annotated[Path, typer.Argument(help="rig.npz of a `rig` sample (nabc data outputs WF rig)")],
            out: OutArg,
            name: Annotated[list[str] | None, typer.Option("--pose", help="named pose (repeatable)")] = None,
            bvh: Annotated[Path | None, typer.Option(help="a BVH clip (CMU / Mixamo joint names), retargeted")] = None,
            fps: Annotated[float | None, typer.Option(help="resample the clip to this frame rate")] = None,
            ground: Annotated[bool, typer.Option(help="put the lowest foot on the ground in every frame")] = False,
            formats: Annotated[str, typer.Option(help="comma-separated: glb, fbx, blend")] = "glb,fbx") -> None:
    """A rigged sample with another motion (named poses or a BVH clip): OUT/animated.<format>,
    animated.png and check.json (the .glb re-read and posed against our LBS, 1 mm gate)."""
    import numpy as np

    from .check import check_glb
    from .poses_io import PoseError, pose_frames
    from .rig_data import Rig, RigError
    from .rigged import write_rigged

    if bool(name) == (bvh is not None):
        _fail("give --pose (one or more) or --bvh")
    out = _out(out)
    try:
        rig = Rig.load(rig_file)
        clips = [pose_frames(n, None, fps, False) for n in name] if name else [pose_frames(None, bvh, fps, ground)]
    except (RigError, PoseError) as exc:
        _fail(str(exc))
    frames = [f for c in clips for f in c["frames"]]
    labels = list(name) if name else [f"frame{k:04d}" for k in range(len(frames))]
    rig = rig.with_motion(np.array([f["theta"] for f in frames]), np.array([f["transl"] for f in frames]), labels,
                          clips[0]["fps"])
    chosen = ["glb"] + [f for f in formats.split(",") if f and f != "glb"]
    try:
        paths = write_rigged(rig, out, "animated", chosen, picture=True)
    except ValueError as exc:
        _fail(str(exc))
    report = check_glb(paths["glb"], rig)
    _write_json(out / "check.json", report)
    if not report["ok"]:
        _fail(report["reason"], 1)
    typer.echo(str(paths["glb"]))


@app.command("build-addon")
def build_addon(out: Annotated[Path, typer.Option(help="folder for the .zip")] = Path("dist")) -> None:
    """Write the installable Blender extension (blender_addons/neural_abc as a .zip)."""
    from .addon_package import build_addon_zip

    path = build_addon_zip(_out(out))
    typer.echo(str(path))


if __name__ == "__main__":  # pragma: no cover
    app(sys.argv[1:])
