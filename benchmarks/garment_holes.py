"""Where a trained model's garments get their holes, and what the extraction makes of them: prints
one JSON line and writes a before/after picture per garment.

For every garment design of a workflow's trained model (its `train` artifact) and that design's
training drape (the `canon` stage's mean-shape garment of its first body):
- the field on the drape: the learned UDF at 20,000 area samples of the drape surface
  (percentiles in mm, and the share above the MeshUDF face filter, 0.35 voxels), and how often
  its gradient points the wrong way (towards the drape) 0-2 voxels off it, by band;
- the named baseline, MeshUDF (gradient votes, `extract_udf(..., outward=None)`), against the
  product's path, the closed offset shell's outer sheet (`compose.garment_mesh`): per mesh the
  hole report against the design's openings (the drape's own boundary loops), F@1cm and
  chamfer against the drape, the share of the drape farther than one voxel from the mesh
  (uncovered: where a hole or a missing patch is) and the median seconds it took.
Pictures (`--out`, default runs/garment_holes): holes_<design>.png, MeshUDF | shell, front and
side, faces on a hole's rim in red, on an opening's rim in blue; holes_sheet.png, all of them.

    python benchmarks/garment_holes.py [WORKFLOW] [--resolution 128] [--out runs/garment_holes] [--repeats 3]
        [--any-version]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

#: The MeshUDF face filter of model.extract.udf (voxels): faces whose centroid's UDF is above it go.
FACE_FILTER_VOXELS = 0.35
HOLE_RGB, OPENING_RGB = np.array([220.0, 40.0, 30.0]), np.array([40.0, 90.0, 220.0])


def rim_colours(vertices: np.ndarray, faces: np.ndarray, openings: int) -> np.ndarray:
    """(F, 3) RGB: the garment colour, faces with an edge on a hole's rim red and on one of the
    `openings` longest loops blue."""
    from core.mesh import face_edges
    from model.extract.meshops import boundary_loop_edges
    from model.generate.render import GARMENT_RGB

    colours = np.broadcast_to(GARMENT_RGB, (len(faces), 3)).copy()
    border, loop, _ = boundary_loop_edges(vertices, faces)
    if len(border) == 0:
        return colours
    n = int(faces.max()) + 1
    keys = border[:, 0] * n + border[:, 1]  # unique_edges' rows, sorted
    edges = np.sort(face_edges(faces), axis=1)
    wanted = edges[:, 0] * n + edges[:, 1]
    at = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
    per_edge = np.where(keys[at] == wanted, loop[at], -1).reshape(3, -1).T  # (F, 3): the loop of each edge
    on_rim = per_edge >= 0
    hole = (on_rim & (per_edge >= openings)).any(1)
    colours[on_rim.any(1) & ~hole] = OPENING_RGB
    colours[hole] = HOLE_RGB
    return colours


#: Distance bands off the drape (voxels) where the learned gradient's direction is checked.
GRADIENT_BANDS = ((0.0, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0))


def wrong_gradients(field, ref: np.ndarray, ref_normals: np.ndarray, h: float, device, seed: int = 0) -> dict:
    """Per distance band off the drape (GRADIENT_BANDS, voxels of h m): the share of points whose
    learned UDF gradient points towards the drape instead of away from it, the side MeshUDF's
    votes read. Points: the drape samples ref (N, 3) moved a uniform distance in the band along
    +-their normals (N, 3), the side drawn at random."""
    import torch

    rng = np.random.default_rng(seed)
    out = {}
    for lo, hi in GRADIENT_BANDS:
        side = rng.choice([-1.0, 1.0], len(ref))[:, None]
        away = side * ref_normals
        p = torch.as_tensor(ref + away * rng.uniform(lo * h, hi * h, (len(ref), 1)), dtype=torch.float32,
                            device=device).requires_grad_(True)
        (grad,) = torch.autograd.grad(field(p).sum(), p)
        out[f"{lo}-{hi}"] = round(float(((grad.cpu().numpy() * away).sum(1) < 0).mean()), 4)
    return out


def measure(v, f, ref, ref_normals, openings: int, spacing: float, seconds: float) -> dict:
    from model.eval.metrics import surface_metrics
    from model.extract.meshops import hole_report, nearest_distance

    row = {"seconds": round(seconds, 2), "faces": int(len(f)), **hole_report(v, f, openings)}
    if len(f):
        m = surface_metrics(v, f, ref, ref_normals)
        row.update(f_score=round(m["f_score"], 4), chamfer_cm=round(m["chamfer_cm"], 3))
        row["uncovered_share"] = round(float((nearest_distance(ref, v) > spacing).mean()), 4)
    return row


def _timed(fn, repeats: int):
    """(median seconds, the last result) of `repeats` calls."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        started = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - started)
    return statistics.median(times), out


def _any_version(root: Path, stage: str) -> list:
    """The ok artifacts of a stage in the store at root whatever code made them, newest first."""
    from pipeline.dag.store import Store

    store = Store(root)
    folders = sorted(store.stage_dir(stage).glob("*/manifest.json"), key=lambda p: -p.stat().st_mtime)
    arts = [store.load(stage, p.parent.name) for p in folders]
    return [a for a in arts if a is not None and a.ok]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("workflow", nargs="?", default="workflows/demo.toml")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--out", type=Path, default=Path("runs/garment_holes"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeats", type=int, default=3, help="extractions timed per mesh (the median is reported)")
    ap.add_argument("--any-version", action="store_true",
                    help="the store's newest train artifact and its canon ones, made by whichever code version")
    args = ap.parse_args()

    import torch
    from PIL import Image

    from core.mesh import boundary_loops
    from core.meshio import read_ply
    from model.eval.metrics import mesh_samples
    from model.extract.grid import GridConfig
    from model.extract.udf import extract_udf
    from model.generate import compose
    from model.generate.render import render_meshes
    from model.train.checkpoint import load_model
    from model.train.shards import garment_object
    from pipeline.canon import artifact as canon_files
    from pipeline.dag import load_workflow
    from pipeline.dag.report import stage_outputs

    wf = load_workflow(args.workflow)
    outputs = (lambda stage: _any_version(wf.root, stage)) if args.any_version else (lambda stage: stage_outputs(wf, stage))
    trained = outputs("train")
    if not trained:
        sys.exit(f"{args.workflow}: no finished train sample; run `nabc data run {args.workflow}` first "
                 "(or --any-version for a store made by other code)")
    model = load_model(trained[0].path / "model", args.device)
    drapes = {}
    for art in sorted(outputs("canon"), key=lambda a: a.sample_id):
        drapes.setdefault(garment_object(art.sample_id), read_ply(art.file(canon_files.MEAN_SHAPE))[:2])
    grid = GridConfig(resolution=args.resolution)
    h = grid.spacing
    z_i = model.identity_codes.codes[:1].detach()  # as the train stage extracts: the first identity
    args.out.mkdir(parents=True, exist_ok=True)
    row: dict = {"benchmark": "garment_holes", "workflow": args.workflow, "resolution": args.resolution,
                 "voxel_mm": round(1000 * h, 2), "torch": torch.__version__, "device": args.device}
    sheet = []
    for g, design in enumerate(model.garment_codes.names):
        if design not in drapes:
            continue
        dv, df = drapes[design]
        openings = boundary_loops(df)
        ref, ref_normals = mesh_samples(dv, df, 20000)
        z_c = model.garment_codes.codes[g:g + 1].detach()
        field = lambda p: model.garment_udf(p[None], z_c.to(model.device), z_i.to(model.device))[0]  # noqa: E731
        with torch.no_grad():
            u = field(torch.as_tensor(ref, dtype=torch.float32, device=model.device)).cpu().numpy()
        entry = {"openings": openings, "drape_vertices": int(len(dv)),
                 "udf_on_drape_mm": {f"p{q}": round(float(np.percentile(u, q)) * 1000, 2) for q in (10, 50, 90, 99)},
                 "udf_above_face_filter_share": round(float((u > FACE_FILTER_VOXELS * h).mean()), 4),
                 "wrong_gradient_share_by_voxels": wrong_gradients(field, ref, ref_normals, h, model.device)}
        t_before, before = _timed(lambda: extract_udf(field, grid, device=model.device), args.repeats)
        entry["meshudf"] = measure(*before, ref, ref_normals, openings, h, t_before)
        t_after, after = _timed(lambda: compose.garment_mesh(model, z_c, grid, z_i), args.repeats)
        entry["shell"] = measure(*after, ref, ref_normals, openings, h, t_after)
        entry["shell_over_meshudf_s"] = round(t_after / max(t_before, 1e-9), 2)
        row[design] = entry
        allv = np.concatenate([m[0] for m in (before, after) if len(m[1])] + [dv])
        bounds = (allv.min(0), allv.max(0))
        panels = [render_meshes([m], [rim_colours(*m, openings)], 320, bounds) for m in (before, after)]
        gap = np.full((panels[0].shape[0], 12, 3), 255, np.uint8)
        pair = np.concatenate([panels[0], gap, panels[1]], axis=1)
        Image.fromarray(pair).save(args.out / f"holes_{design}.png")
        sheet.append(pair)
    if sheet:  # every garment, one row each: MeshUDF front | side, then the shell's
        Image.fromarray(np.concatenate(sheet, axis=0)).save(args.out / "holes_sheet.png")
    print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
