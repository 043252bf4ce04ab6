"""`nabc model ...`: train, evaluate, fit, generate, interpolate, edit and animate four-space models.

Samples are given as JSON: {"identity": 0 | "name" | "random" | "mean" | [codes] | "file.npy",
"garment": (same), "shape": "mean" | {"height": 0.8, ...} | [6 values], "pose": "t_pose" |
"bvh:clip.bvh:12" | "pose.npy"}; missing keys mean training object 0, mean shape, rest pose.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False,
                  help="Four-space implicit model: train, eval, fit, generate, interpolate, edit, animate.")

ModelArg = Annotated[Path, typer.Argument(help="model folder (model.safetensors + model.json), e.g. a training out dir")]
OutArg = Annotated[Path, typer.Argument(help="output folder")]
ModelOutArgs = Annotated[list[Path], typer.Argument(
    metavar="[MODEL] OUT", show_default=False,
    help="the model folder (model.safetensors + model.json; left out: the shipped checkpoint, "
         "checkpoints/open_model, or $NABC_MODEL) and the output folder")]
Resolution = Annotated[int, typer.Option(help="extraction grid points along the longest side")]
Device = Annotated[str, typer.Option(help="cpu or cuda")]
Seed = Annotated[int, typer.Option(help="seed of random codes")]
_MESH_FORMATS = ("ply", "obj", "stl", "off", "glb")  # core.meshio.MESH_FORMATS (a literal: start-up imports no numpy)


def _mesh_format(value: str) -> str:
    """Checked before any work: a fit must not run for half a minute and then fail to write."""
    if value.lower() not in _MESH_FORMATS:
        raise typer.BadParameter(f"{value!r} is not a mesh format; use one of {', '.join(_MESH_FORMATS)}")
    return value.lower()


MeshFormat = Annotated[str, typer.Option("--mesh-format", callback=_mesh_format,
                                         help="mesh files as ply, obj, stl, off or glb (PLY through our writer, "
                                              "the others through trimesh)")]


def _fail(message: str) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(2)


def _default_model() -> Path:
    """The model of a command given none: the shipped checkpoint or $NABC_MODEL (model.shipped)."""
    from model.shipped import default_model_dir

    try:
        return default_model_dir()
    except FileNotFoundError as exc:
        _fail(str(exc))


def _model_and_out(paths: list[Path]) -> tuple[Path, Path]:
    """[MODEL] OUT: both given, or OUT alone with the default model."""
    if len(paths) == 2:
        return paths[0], paths[1]
    if len(paths) != 1:
        _fail(f"give [MODEL] OUT (a model folder and an output folder, or the output folder alone for the "
              f"shipped model), not {len(paths)} paths")
    return _default_model(), paths[0]


def _setup(paths: list[Path], resolution: int, device: str):
    """The model, its mesher and the output folder of a [MODEL] OUT command."""
    from model.extract.grid import GridConfig
    from model.generate.session import Mesher
    from model.train.checkpoint import CheckpointError, load_model

    model_dir, out = _model_and_out(paths)
    try:
        model = load_model(model_dir, device)
    except CheckpointError as exc:
        _fail(str(exc))
    return model, Mesher(model, GridConfig(resolution=resolution)), out


def _resolve(model, text: Optional[str], seed: int):
    import numpy as np

    from model.generate.session import parse_spec, resolve

    try:
        return resolve(model, parse_spec(text), np.random.default_rng(seed))
    except (ValueError, OSError) as exc:
        _fail(str(exc))


def _config_data(path: Path) -> dict:
    """A config file's data: TOML (.toml, comments allowed) or JSON."""
    import json
    import tomllib

    try:
        return tomllib.loads(path.read_text()) if path.suffix == ".toml" else json.loads(path.read_text())
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not valid {'TOML' if path.suffix == '.toml' else 'JSON'} ({exc})") from None


@app.command()
def train(
    data: Annotated[Path, typer.Argument(help="a shard dataset (a folder with index.json, e.g. the `shards` stage's "
                                              "dataset/), an npz folder (<root>/names.json + <root>/<stage>/*.npz), "
                                              "or 'demo' to build demo data")],
    out: OutArg,
    config: Annotated[Optional[Path], typer.Option(help="TrainConfig as .json or .toml, e.g. workflows/midgrid_train.toml "
                                                        "(default: the small CPU config)")] = None,
    stage: Annotated[Optional[list[str]], typer.Option(help="run only these stages (repeatable)")] = None,
    resume: Annotated[bool, typer.Option(help="continue from out's latest checkpoint")] = True,
    device: Annotated[str, typer.Option(help="cpu or cuda (under torchrun each process takes GPU LOCAL_RANK)")] = "cpu",
    budget: Annotated[Optional[float], typer.Option(help="total training seconds (split by stage time_share)")] = None,
    progress: Annotated[bool, typer.Option(help="progress bars")] = True,
) -> None:
    """Train (or resume) a model in stages; writes checkpoints, model files and curves.png into OUT.

    On several GPUs: `torchrun --standalone --nproc_per_node N --no-python nabc model train ...
    --device cuda` (data-parallel: each process draws its own batches, gradients are averaged,
    rank 0 writes)."""
    import json

    from core.config import build_config
    from model.train.checkpoint import CheckpointError
    from model.train.config import TrainConfig
    from model.train.data import DataError, load_npz_folder
    from model.train.small import small_train_config
    from model.train.trainer import train as run

    try:
        cfg = build_config(TrainConfig, _config_data(config)) if config else small_train_config()
        if str(data) == "demo":
            from pipeline.training.demo_data import make_demo_data

            source = make_demo_data()[0]
        elif (data / "index.json").is_file():
            import os

            from model.train.shards import ShardData

            # Under torchrun each rank streams its own share of the shards.
            source = ShardData(data, seed=cfg.seed, rank=int(os.environ.get("RANK", 0)),
                               world_size=int(os.environ.get("WORLD_SIZE", 1)))
        else:
            source = load_npz_folder(str(data))
        result = run(cfg, source, out, stages=tuple(stage) if stage else None, resume=resume,
                     device=device, budget_s=budget, progress=progress)
    except (ValueError, DataError, CheckpointError, OSError) as exc:
        _fail(str(exc))
    if result.rank == 0:  # one report per run, not one per process
        for name, s in result.stages.items():
            typer.echo(f"{name}: {json.dumps(s)}")
        typer.echo(f"model and curves in {out}")


@app.command("make-demo-data")
def make_demo_data_cmd(out: OutArg) -> None:
    """Build small real training data (Anny bodies, box-mesh garments) as an npz folder."""
    from model.train.data import save_npz_folder
    from pipeline.training.demo_data import make_demo_data

    save_npz_folder(make_demo_data()[0], str(out))
    typer.echo(f"demo data in {out}")


@app.command()
def generate(
    paths: ModelOutArgs,
    sample: Annotated[Optional[str], typer.Option(help='sample JSON, e.g. \'{"identity": "random", "pose": "t_pose"}\'')] = None,
    count: Annotated[int, typer.Option(help="samples to draw (random codes differ per sample)")] = 1,
    unified: Annotated[bool, typer.Option(help="also write <stem>_clothed.ply: the clothed body as one surface of "
                                               "the unified field min(|f_i|, f_c), deformed to the sample")] = False,
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0, mesh_format: MeshFormat = "ply",
) -> None:
    """Generate clothed bodies (body and garment .ply, a picture each) from codes, shapes and poses;
    garment vertices inside the body are pushed out (the collision fix)."""
    import numpy as np

    from core.meshio import write_mesh
    from model.generate import compose
    from model.generate.render import render_sample_png
    from model.generate.session import write_sample

    model, mesher, out = _setup(paths, resolution, device)
    for k in range(count):
        s = _resolve(model, sample, seed + k)
        meshes = mesher.meshes(s)
        paths = write_sample(meshes, out, f"sample{k:03d}", mesh_format)
        paths.append(render_sample_png(meshes.body, meshes.garment, out / f"sample{k:03d}.png"))
        if unified:
            v, f = compose.unified_mesh(model, s.z_i, s.z_c, mesher.grid)
            posed = not np.allclose(s.theta, 0.0)
            v = compose.deform_vertices(model, v, s.z_i, s.z_c, s.beta_s, s.theta if posed else None,
                                        mesher.rest_joints(s.beta_s) if posed else None)
            paths.append(write_mesh(out / f"sample{k:03d}_clothed.{mesh_format}", v, f))
        typer.echo("\n".join(str(p) for p in paths))


@app.command()
def interpolate(
    paths: ModelOutArgs,
    space: Annotated[str, typer.Option(help="identity, clothing, shape or pose")],
    a: Annotated[str, typer.Option(help="sample JSON at t = 0")] = "{}",
    b: Annotated[str, typer.Option(help="sample JSON at t = 1 (only SPACE is taken from it)")] = '{"identity": 1}',
    steps: Annotated[int, typer.Option(min=2, help="number of samples, ends included")] = 5,
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0, mesh_format: MeshFormat = "ply",
) -> None:
    """Walk one space linearly between two samples: meshes per step and a picture strip."""
    from model.generate.render import render_strip_png
    from model.generate.session import SPACES, write_sample

    if space not in SPACES:
        _fail(f"space must be one of {', '.join(SPACES)}")
    model, mesher, out = _setup(paths, resolution, device)
    sa, sb = _resolve(model, a, seed), _resolve(model, b, seed + 1)
    frames = []
    for k in range(steps):
        m = mesher.meshes(sa.mix(sb, space, k / (steps - 1)))
        write_sample(m, out, f"{space}_{k:02d}", mesh_format)
        frames.append((m.body, m.garment))
    typer.echo(str(render_strip_png(frames, out / f"interpolate_{space}.png")))


@app.command()
def edit(
    paths: ModelOutArgs,
    a: Annotated[str, typer.Option(help="sample JSON to edit")] = "{}",
    b: Annotated[str, typer.Option(help="sample JSON to take codes from")] = '{"identity": 1, "garment": 1}',
    swap: Annotated[list[str], typer.Option(help="space(s) to take from B: identity, clothing, shape, pose")] = ["clothing"],
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0, mesh_format: MeshFormat = "ply",
) -> None:
    """Swap codes between two samples: writes A, B, and A with B's chosen spaces (+ a strip)."""
    from model.generate.render import render_strip_png
    from model.generate.session import SPACES, write_sample

    bad = [s for s in swap if s not in SPACES]
    if bad:
        _fail(f"unknown space(s) {bad}; use {', '.join(SPACES)}")
    model, mesher, out = _setup(paths, resolution, device)
    sa, sb = _resolve(model, a, seed), _resolve(model, b, seed + 1)
    edited = sa
    for s in swap:
        edited = edited.swap(sb, s)
    frames = []
    for stem, s in (("a", sa), ("b", sb), ("a_with_b_" + "_".join(swap), edited)):
        m = mesher.meshes(s)
        write_sample(m, out, stem, mesh_format)
        frames.append((m.body, m.garment))
    typer.echo(str(render_strip_png(frames, out / "edit.png")))


@app.command()
def animate(
    paths: ModelOutArgs,
    bvh: Annotated[Optional[Path], typer.Option(help="BVH clip (CMU/Mixamo joint names) to follow")] = None,
    poses: Annotated[Optional[str], typer.Option(help="comma-separated named poses, instead of a BVH")] = None,
    every: Annotated[int, typer.Option(min=1, help="keep every k-th frame")] = 1,
    fps: Annotated[Optional[float], typer.Option(help="resample the BVH to this rate first")] = None,
    sample: Annotated[Optional[str], typer.Option(help="sample JSON (its pose is ignored)")] = None,
    physics: Annotated[Optional[str], typer.Option(
        "--physics", metavar="SAMPLE",
        help="simulate the sample's garment (a sample JSON file or text, or a fit's folder with sample.json) "
             "with the pose stage's Newton cloth on its body moving along --bvh, frame by frame, and judge "
             "every frame by the pose gates: frames/, physics.json, physics_strip.png, physics_vs_pose.png")] = None,
    self_contact: Annotated[bool, typer.Option(
        help="--physics: cloth self-contact (1.7-2.3x slower per frame)")] = False,
    chunk_frames: Annotated[int, typer.Option(min=1, help="--physics: clip frames simulated per chunk (a progress "
                                                          "line each)")] = 60,
    arm_clearance: Annotated[Optional[float], typer.Option(
        min=0.0, help="--physics: m the forearms and hands keep from the torso and legs, each arm raised just "
                      "enough along the clip so that cloth has room there (0: the clip as it is; default "
                      "PhysicsConfig's, 0.08)")] = None,
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0, mesh_format: MeshFormat = "ply",
) -> None:
    """Pose one clothed body along a motion: meshes per frame and a strip of up to 8 frames. With
    --physics the sample's garment is simulated on its moving body instead, every frame judged by
    the pose stage's gates and compared with this pose-space animation."""
    import numpy as np

    from model.generate import codes
    from model.generate.render import render_strip_png
    from model.generate.session import write_sample

    if physics is not None:
        if sample is not None:
            _fail("give the sample once: --physics SAMPLE takes it, leave out --sample")
        if bvh is None or poses is not None:
            _fail("--physics simulates along a clip: give --bvh CLIP.bvh (not --poses)")
        if fps is not None:
            _fail("--physics runs at the simulator's frame rate (60 fps, the pose stage's frame_dt); leave out "
                  "--fps and use --every K to write every K-th frame")
        _animate_physics(paths, physics, bvh, every, self_contact, chunk_frames, arm_clearance, resolution, device,
                         seed, mesh_format)
        return
    if (bvh is None) == (poses is None):
        _fail("give exactly one of --bvh or --poses")
    try:
        thetas = codes.bvh_poses(bvh, fps) if bvh else np.stack([codes.pose_from_spec(p.strip()) for p in poses.split(",")])
    except (ValueError, OSError) as exc:
        _fail(str(exc))
    model, mesher, out = _setup(paths, resolution, device)
    base = _resolve(model, sample, seed)
    frames = []
    for k, theta in enumerate(thetas[::every]):
        base.theta = theta
        m = mesher.meshes(base)
        write_sample(m, out, f"frame{k:04d}", mesh_format)
        frames.append((m.body, m.garment))
    pick = np.linspace(0, len(frames) - 1, min(8, len(frames))).round().astype(int)
    typer.echo(str(render_strip_png([frames[i] for i in pick], out / "animation.png")))


def _physics_sample(text: str) -> tuple[str, dict]:
    """(where it came from, the spec) of --physics: a fit's folder (its sample.json), a JSON file or
    JSON text; it must name a garment."""
    from model.generate.session import parse_spec

    path = Path(text)
    if path.is_dir():
        path = path / "sample.json"
        if not path.is_file():
            _fail(f"{path.parent}: no sample.json there; give a fit's output folder (`nabc model fit ... --out DIR` "
                  "writes DIR/sample.json) or a sample JSON file")
        text = str(path)
    elif not text.lstrip().startswith("{") and not path.is_file():
        _fail(f"{text}: no such sample file; give a sample JSON file, a fit's folder or JSON text such as "
              "'{\"identity\": 0, \"garment\": 0}'")
    try:
        spec = parse_spec(text)
    except (ValueError, OSError) as exc:  # json.JSONDecodeError is a ValueError
        _fail(f"{text}: not a sample spec ({exc})")
    if "garment" not in spec:
        _fail(f"{text}: the sample has no \"garment\" code, and --physics simulates a garment; use a clothed fit's "
              "sample.json (a --body-only fit has none) or add \"garment\": 0 (a training garment) to the sample")
    spec.pop("pose", None)  # the clip poses the body (a fit's pose.npy need not travel with its sample.json)
    return (str(path) if path.is_file() else "json"), spec


def _animate_physics(paths, text, bvh, every, self_contact, chunk_frames, arm_clearance, resolution, device, seed,
                     mesh_format):
    """`animate --physics`: the sample's garment simulated along the clip
    (`pipeline.sim.physics_animate.animate_physics`; its module doc lists the files)."""
    import dataclasses

    import numpy as np

    from model.body.retarget import load_bvh
    from model.generate.session import resolve
    from pipeline.sim.config import SolverConfig
    from pipeline.sim.fitted import GarmentError
    from pipeline.sim.physics_animate import PhysicsConfig, animate_physics

    source, spec = _physics_sample(text)
    rate = 1.0 / SolverConfig().frame_dt
    try:
        thetas = load_bvh(bvh, fps=rate).theta
    except (ValueError, OSError) as exc:
        _fail(f"{bvh}: cannot read the clip ({exc}); give a BVH file with CMU or Mixamo joint names")
    model, _, out = _setup(paths, resolution, device)
    try:
        s = resolve(model, spec, np.random.default_rng(seed))
        cfg = PhysicsConfig(self_contact=self_contact, chunk_frames=chunk_frames, every=every, resolution=resolution)
        if arm_clearance is not None:
            cfg = dataclasses.replace(cfg, arms=dataclasses.replace(cfg.arms, distance=arm_clearance))
        report = animate_physics(model, s, thetas, out, cfg, device=device, mesh_format=mesh_format,
                                 progress=lambda line: typer.echo(line, err=True),
                                 clip={"bvh": str(bvh), "frames": int(len(thetas)), "fps": rate, "sample": source})
    except GarmentError as exc:
        _fail(f"{source}: {exc}")
    except ValueError as exc:
        _fail(str(exc))
    m, t = report["summary"], report["timings"]
    typer.echo(f"physics: {m['passed']}/{m['frames']} frames pass the pose gate ({m['passed_raw']} before the "
               f"collision push), largest stretch {m['max_stretch']:.2f}, self-intersection "
               f"{m['max_self_intersection_ratio']:.3f} pairs per triangle, {m['max_penetrating_raw']} vertices inside "
               f"at most; pose-space difference {m['pose_space_mean_m'] * 100:.1f} cm mean, "
               f"{m['pose_space_max_m'] * 100:.1f} cm largest; {t['total_s']:.0f} s"
               + (f"; stopped: {m['failure']}" if m["failure"] else ""))
    typer.echo(f"files in {out}")


@app.command()
def export(
    model_dir: ModelArg, out: OutArg,
    bf16: Annotated[bool, typer.Option(help="store the weights and codes as bfloat16 (half the size; loads back "
                                            "into float32 networks)")] = True,
) -> None:
    """Copy a trained model (model.safetensors + model.json) to OUT, without its checkpoints,
    optionally in bfloat16: the form to ship or hand to the add-on."""
    import torch

    from model.train.checkpoint import CheckpointError, load_model, save_model

    try:
        folder = save_model(load_model(model_dir), out, torch.bfloat16 if bf16 else None)
    except (CheckpointError, OSError) as exc:
        _fail(str(exc))
    size = (folder / "model.safetensors").stat().st_size
    typer.echo(f"{folder / 'model.safetensors'}: {size / 1e6:.1f} MB")


@app.command("default")
def default_cmd() -> None:
    """Print, as JSON, the model folder the commands use when given none: the shipped checkpoint
    (checkpoints/open_model) or $NABC_MODEL, and its model card (the Blender add-on asks this)."""
    import json

    folder = _default_model()
    card = folder / "MODEL_CARD.md"
    typer.echo(json.dumps({"folder": str(folder), "card": str(card) if card.is_file() else None}))


@app.command()
def fit(
    input: Annotated[Path, typer.Argument(help="a scan (.ply/.obj/.stl/.off/.glb mesh, .ply/.npy/.xyz/.pcd points), "
                                               "a depth map (16-bit .png in mm, or float .npy in m, with --intrinsics; "
                                               "or an organised .pcd frame), or an image with --parsing")],
    model_dir: Annotated[Optional[Path], typer.Option(
        "--model", help="trained model folder (model.safetensors + model.json; default: the shipped checkpoint, "
                        "checkpoints/open_model, or $NABC_MODEL)")] = None,
    out: Annotated[Optional[Path], typer.Option(help="output folder (default: <input stem>_fit beside the input)")] = None,
    units: Annotated[Optional[str], typer.Option(help="scan units m, cm or mm (default: from its height)")] = None,
    up: Annotated[Optional[str], typer.Option(help="the input's up axis, e.g. y or -z (default: detected)")] = None,
    facing: Annotated[Optional[str], typer.Option(help="the direction the person faces in the input, e.g. -y or +z "
                                                       "(default: detected from the feet); depth maps: camera "
                                                       "(default) or away (seen from behind)")] = None,
    intrinsics: Annotated[Optional[tuple[float, float, float, float]],
                          typer.Option(help="depth maps and images: pinhole fx fy cx cy (pixels); an image without "
                                            "it gets a weak-perspective camera")] = None,
    parsing: Annotated[Optional[Path], typer.Option(
        help="images: the human-parsing map of INPUT (a PNG of label indices, one per pixel, as a parser writes it; "
             "or a person mask with --labels mask)")] = None,
    labels: Annotated[str, typer.Option(help="images: the parsing's label set: lip, cihp, atr, pascal, mask, or a "
                                             ".toml mapping label indices to background / skin / garment / other")] = "lip",
    mask: Annotated[Optional[Path], typer.Option(help="depth maps: a PNG, nonzero where the person is")] = None,
    box: Annotated[Optional[tuple[int, int, int, int]], typer.Option(
        help="depth maps without a mask: u0 v0 u1 v1, pixels around the person (a detector's box); the person is "
             "the depth-continuous region above the floor that fills the box's middle")] = None,
    depth_scale: Annotated[Optional[float], typer.Option(help="depth maps: metres per stored unit (PNG default 0.001)")] = None,
    max_depth: Annotated[Optional[float], typer.Option(help="depth maps without a mask: keep pixels closer (m)")] = None,
    body_only: Annotated[bool, typer.Option(help="fit the body alone (no clothing space): the baseline")] = False,
    cleanup: Annotated[bool, typer.Option(help="scans: merge duplicate vertices, drop non-manifold edges and small "
                                               "floating shells, decimate over 400k faces (each step in fit.json)")] = True,
    steps: Annotated[tuple[int, int, int], typer.Option(help="optimiser steps of the rigid, body and clothed stages")] = (100, 150, 120),
    refine: Annotated[int, typer.Option(min=0, help="steps of the non-rigid refinement of the fitted meshes toward the "
                                                    "input (0: none); writes fit_refined_*")] = 0,
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0, mesh_format: MeshFormat = "ply",
    progress: Annotated[bool, typer.Option(help="stage, step and loss while fitting (a bar on a terminal, "
                                                "a line every 50 steps otherwise; on stderr)")] = True,
    threads: Annotated[int, typer.Option(min=1, help="torch CPU threads. 1 by default: beside other work on 2 cores, "
                                                     "2 threads took 81 s where 1 took 18 s (threads that wait for "
                                                     "each other spin); the result depends on the count")] = 1,
) -> None:
    """Fit a trained model to a clothed scan or a depth map: placement, pose, shape, identity and
    clothing codes, coarse to fine, the networks frozen; optionally refine the meshes vertex by
    vertex. Writes the fitted meshes, the fit as a sample spec (sample.json: `edit` / `animate`
    take it), fit.json (how the input was read; the metrics: chamfer both ways in cm, normal
    consistency, F@1cm, and for depth maps the silhouette IoU and the depth error in the mask),
    fit.png, and for depth maps residual.png. An image with its parsing map (--parsing) is fitted
    to the silhouettes of its skin, garment and person: fit.json has their IoUs, overlay.png shows
    them over the image. The folder appears only when the fit is complete."""
    import torch

    from model.body import BodyModel
    from model.fit import FitInputError, load_depth, load_scan
    from model.fit.cleanup import CleanupConfig
    from model.fit.optimise import FitConfig
    from model.fit.outputs import write_fit
    from model.fit.progress import FitProgress
    from model.fit.run import fit_input
    from model.train.checkpoint import CheckpointError, load_model

    from core.pcd import pcd_is_organised

    is_image = parsing is not None
    is_depth = not is_image and (intrinsics is not None or box is not None
                                 or (input.suffix.lower() == ".pcd" and pcd_is_organised(input)))
    torch.set_num_threads(threads)
    if model_dir is None:
        model_dir = _default_model()
    try:
        model = load_model(model_dir, device)
        if is_image:
            from model.fit.image import load_image

            given = [flag for flag, value in (("--mask", mask), ("--box", box), ("--depth-scale", depth_scale),
                                              ("--max-depth", max_depth), ("--units", units), ("--up", up)) if value]
            if given:
                raise FitInputError(f"{input}: {', '.join(given)} not for an image fit (--parsing): an "
                                    "image has no depth; its camera is --intrinsics or a weak-perspective guess")
            data = load_image(None if input.resolve() == parsing.resolve() else input, parsing, labels=labels,
                              intrinsics=intrinsics, facing=facing)
        elif is_depth:
            data = load_depth(input, intrinsics=intrinsics, mask=mask, box=box, depth_scale=depth_scale, up=up,
                              facing=facing, max_depth=max_depth)
        else:
            if mask is not None or depth_scale is not None or max_depth is not None:
                raise FitInputError(f"{input}: --mask, --depth-scale and --max-depth are for depth maps; a depth map "
                                    "needs --intrinsics fx fy cx cy (an organised .pcd carries its own)")
            data = load_scan(input, units=units, up=up, facing=facing, cleanup=CleanupConfig(enabled=cleanup))
        cfg = FitConfig(clothing=not body_only, steps=dict(zip(("rigid", "body", "clothed"), steps)), seed=seed)
        run = fit_input(model, BodyModel(), data, cfg, resolution=resolution, refine=refine, seed=seed,
                        progress=FitProgress(enabled=progress))
    except (CheckpointError, FitInputError, ValueError, OSError) as exc:
        _fail(str(exc))
    folder = out or input.parent / f"{input.stem}_fit"
    metrics, refined = run.metrics, run.refined
    write_fit(folder, data, run.result, run.meshes.body, run.meshes.garment, metrics,
              {"seconds": round(run.seconds, 2), "body_only": body_only, "steps": dict(cfg.steps), "threads": threads},
              refined=refined, pushed_out=run.meshes.pushed_out, frames=run.frames, mesh_format=mesh_format)
    for key in ("units", "up", "facing", "distance_m"):  # how the input was read: the normalisation is explicit
        if isinstance(data.report.get(key), dict):
            typer.echo(f"{key}: {data.report[key].get('value')} ({data.report[key].get('decided_by', '')})")
    typer.echo(f"fit: {_fit_line(metrics)}, {run.seconds:.0f} s")
    if refined is not None:
        typer.echo(f"refined ({refine} steps): {_fit_line(refined[2]['after'])}, {refined[2]['seconds']:.0f} s")
    typer.echo(f"files in {folder}")


def _fit_line(m: dict) -> str:
    """One line of a fit's metrics (chamfer both ways, F; for depth maps IoU and depth error)."""
    if "iou_garment" in m:  # an image fit: silhouettes only
        return (f"silhouette IoU {m['silhouette_iou']:.3f} (skin {m['iou_skin']:.3f}, garment "
                f"{m['iou_garment']:.3f})")
    line = (f"chamfer {m.get('chamfer_cm', float('nan')):.2f} cm (fit to input {m.get('pred_to_ref_cm', float('nan')):.2f}, "
            f"input to fit {m.get('ref_to_pred_cm', float('nan')):.2f}), F@1cm {m.get('f_score', float('nan')):.3f}")
    if "silhouette_iou" in m:
        line += f", silhouette IoU {m['silhouette_iou']:.3f}, depth error {m['depth_error_cm']:.2f} cm in the mask"
    return line


@app.command("eval")
def eval_cmd(
    model_dir: ModelArg,
    dataset: Annotated[Path, typer.Argument(help="the shard dataset the model was trained on, with a held-out split "
                                                 "(a folder with index.json; see [stages.shards] held_out)")],
    out: Annotated[Optional[Path], typer.Option(help="output folder (default: MODEL_DIR/eval)")] = None,
    fit_steps: Annotated[int, typer.Option(min=0, help="optimiser steps per fitted code")] = 300,
    fit_points: Annotated[int, typer.Option(min=1, help="samples per fitting step")] = 8192,
    max_per_space: Annotated[int, typer.Option(min=1, help="at most this many samples per space")] = 16,
    pictures: Annotated[bool, typer.Option(help="a picture per sample (reconstruction by error | reference)")] = True,
    resolution: Resolution = 128, device: Device = "cpu", seed: Seed = 0,
) -> None:
    """Reconstruct the dataset's held-out identities, shapes, garment designs and poses with the
    networks frozen (codes fitted to the held-out samples) and report per space chamfer (cm, both
    directions), normal consistency and F-score at 1 cm: OUT/eval.json, OUT/eval.txt, OUT/pictures."""
    from model.eval.evaluate import EvalConfig, evaluate, summary_table
    from model.eval.fit import FitConfig
    from model.train.checkpoint import CheckpointError, load_model

    try:
        model = load_model(model_dir, device)
        cfg = EvalConfig(fit=FitConfig(steps=fit_steps, points=fit_points, seed=seed), resolution=resolution,
                         max_per_space=max_per_space, pictures=pictures)
        report = evaluate(model, dataset, out or model_dir / "eval", cfg)
    except (CheckpointError, ValueError, OSError) as exc:  # bad dataset/index/shard errors are ValueErrors
        _fail(str(exc))
    typer.echo(summary_table(report["summary"]), nl=False)
    typer.echo(f"eval.json, eval.txt and pictures in {out or model_dir / 'eval'}")


if __name__ == "__main__":
    app()
