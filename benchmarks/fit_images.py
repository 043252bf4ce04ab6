"""Benchmark of fitting parsed images (`nabc model fit IMAGE --parsing`): prints one JSON line.

Inputs are made from a DAG store's `canon` artifacts (each sample's posed body and garment
meshes; the first pose of each): both meshes rendered together from 3.5 m in front into a
512 x 768 pinhole camera (fx = fy = 1200 px: the person about 580 px tall, a full-length
photo), each pixel the part of the nearest face (`model.fit.parsing.render_parts`: the parsing
a perfect parser would give), written as a LIP label PNG and read back through
`model.fit.image.load_image` with the camera's intrinsics. Each is fitted with the clothing
space and with the body alone (the named baseline) at the same step budget. Metrics:
- silhouette IoU per part (skin, garment) and of the person, the fit rendered into the camera;
- 3D chamfer (cm, both ways) against the record's posed surfaces, after the one correction an
  image cannot make: the fit scaled about the camera's centre (which leaves its image unchanged)
  so that its centroid's distance matches the record's;
- the same 3D chamfer of the fitted body alone against the record's body: the body under the
  clothes, which a body-only fit has to guess from their outline.
Medians over the samples; `clothed_vs_body` and `body_under_clothes_vs_body` are ratios of the
mean chamfers (clothed fit over body-only fit). With `--refine N`, each fit is also refined vertex
by vertex toward the silhouettes (`model.fit.refine`, as `nabc model fit --refine N`) and each
mode's "refined" holds the same medians of the refined meshes.

A real frame (`--frame FRAME.pcd --box u0 v0 u1 v1`, an organised RGB-D cloud such as PCL's
five_people.pcd, see benchmarks/real_inputs.toml): its colour image, and the person selected
from its depth as `nabc model fit FRAME.pcd --box` selects them, as a plain mask (`--labels
mask`: no parts), fitted with the cloud's fitted intrinsics; the person IoU of both fits.

    python benchmarks/fit_images.py MODEL STORE [--count 4] [--steps 100 150 120] [--refine 300] [--out DIR]
    python benchmarks/fit_images.py MODEL --frame FRAME.pcd --box 355 95 475 470 --facing away [--refine 300] [--out DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

SIZE, K, DISTANCE = (512, 768), (1200.0, 1200.0, 255.5, 383.5), 3.5
MODES = ("clothed", "body_only")


def canon_records(store: Path, count: int) -> list[tuple[str, tuple, tuple]]:
    """(sample id, posed body (V, 3), (F, 3), posed garment (N, 3), (G, 3)) of up to `count`
    canon artifacts of a DAG store, in sample order: their first pose."""
    from pipeline.bodies.artifact import body_model

    faces = np.asarray(body_model().faces, np.int64)
    found = []
    for d in sorted((store / "canon").iterdir()):
        if (d / "manifest.json").is_file() and (d / "canon.npz").is_file():
            sid = json.loads((d / "manifest.json").read_text())["sample_id"]
            with np.load(d / "canon.npz") as c:
                found.append((sid, (c["posed_body"][0].astype(np.float64), faces),
                              (c["posed"][0].astype(np.float64), c["faces"].astype(np.int64))))
    return sorted(found, key=lambda r: r[0])[:count]


def record_camera(body, garment):
    """The benchmark's camera: DISTANCE in front (our -Y) of the middle of the person, level."""
    from model.fit.inputs import Camera

    pts = np.concatenate([body[0], garment[0]])
    mid = 0.5 * (pts.min(0) + pts.max(0))
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera x, y, z -> ours X, -Z, +Y
    pose[:3, 3] = mid - [0.0, DISTANCE, 0.0]
    return Camera(pose=pose, intrinsics=K, size=SIZE)


def chamfer_up_to_depth(fit, data, camera, reference: np.ndarray, reference_body: np.ndarray) -> dict:
    """3D metrics of fitted meshes (ours, the fit's frame) against the record's surface points
    (M, 3) and its body's alone (its frame), in the record camera's coordinates, the fit scaled
    about the camera: chamfer_cm of the clothed surface, body_chamfer_cm of the body under the
    clothes (the fitted body against the record's)."""
    from model.eval.metrics import surface_metrics
    from model.fit.camera import to_camera
    from model.generate.compose import union_meshes

    v, f = union_meshes([fit.body, fit.garment])
    pc = to_camera(v, data.camera)  # the fit in its camera's coordinates: the same image as the record's
    ref = to_camera(reference, camera)
    s = float(ref.mean(0) @ pc.mean(0) / (pc.mean(0) @ pc.mean(0)))
    m = surface_metrics(s * pc, f, ref)
    body = surface_metrics(s * to_camera(fit.body[0], data.camera), fit.body[1], to_camera(reference_body, camera))
    return {"chamfer_cm": m["chamfer_cm"], "pred_to_ref_cm": m["pred_to_ref_cm"],
            "ref_to_pred_cm": m["ref_to_pred_cm"], "body_chamfer_cm": body["chamfer_cm"], "depth_scale": round(s, 4)}


def real_frame(model, body, args) -> None:
    """The --frame run (module doc): one JSON line with both fits' person IoU."""
    from PIL import Image

    from model.fit import load_depth
    from model.fit.image import load_image
    from model.fit.optimise import FitConfig
    from model.fit.outputs import write_fit
    from model.fit.run import fit_input

    depth = load_depth(args.frame, box=tuple(args.box), facing=args.facing)
    colours = depth.picture
    if colours is None:
        raise SystemExit(f"{args.frame}: no rgb / rgba field: the image fit needs the frame's colours")
    out = args.out or Path("runs/fit_images_frame")
    out.mkdir(parents=True, exist_ok=True)
    Image.fromarray(colours).save(out / "frame.png")
    Image.fromarray(depth.mask.astype(np.uint8) * 255).save(out / "mask.png")
    data = load_image(out / "frame.png", out / "mask.png", labels="mask",
                      intrinsics=tuple(depth.report["intrinsics"]), facing=args.facing)
    rows = {}
    for mode in MODES:
        cfg = FitConfig(clothing=mode == "clothed", steps=dict(zip(("rigid", "body", "clothed"), args.steps)))
        started = time.monotonic()
        run = fit_input(model, body, data, cfg, resolution=args.resolution, refine=args.refine)
        refine_s = run.refined[2]["seconds"] if run.refined is not None else 0.0
        rows[mode] = {"silhouette_iou": round(run.metrics["silhouette_iou"], 4),
                      "seconds": round(time.monotonic() - started - refine_s, 1),
                      "design": run.result.clothing_start.get("design")}
        if run.refined is not None:
            rows[mode]["refined"] = {"silhouette_iou": round(run.refined[2]["after"]["silhouette_iou"], 4),
                                     "seconds": run.refined[2]["seconds"]}
        write_fit(out / mode, data, run.result, run.meshes.body, run.meshes.garment, run.metrics,
                  {"body_only": mode == "body_only", "steps": dict(run.cfg.steps)}, refined=run.refined)
    print(json.dumps({"benchmark": "fit_images", "frame": str(args.frame), "box": args.box, "labels": "mask",
                      "refine": args.refine,
                      "person_pixels": int(depth.mask.sum()), **rows, "baseline": "body_only"}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("store", nargs="?", help="a DAG store root with canon artifacts (e.g. runs/demo)")
    ap.add_argument("--frame", type=Path, help="an organised RGB-D .pcd: its image and depth-selected person mask")
    ap.add_argument("--box", type=int, nargs=4, help="with --frame: u0 v0 u1 v1 around the person")
    ap.add_argument("--facing", default=None, help="with --frame: camera or away")
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--steps", type=int, nargs=3, default=(100, 150, 120))
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--refine", type=int, default=0, help="steps of the refinement toward the silhouettes (0: none)")
    ap.add_argument("--out", type=Path, help="write each fit's folder (overlay.png, fit.json) here")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    import tempfile

    import torch
    from PIL import Image

    from core.mesh import sample_surface, surface_points
    from model.body import BodyModel
    from model.fit.image import load_image
    from model.fit.optimise import FitConfig
    from model.fit.outputs import write_fit
    from model.fit.parsing import parts_as_labels, render_parts
    from model.fit.run import fit_input
    from model.train.checkpoint import load_model

    torch.set_num_threads(args.threads)
    model, body = load_model(Path(args.model)), BodyModel()
    if args.frame is not None:
        return real_frame(model, body, args)
    rows = {m: [] for m in MODES}
    rng = np.random.default_rng(0)
    if args.store is None:
        raise SystemExit("pass a DAG store (e.g. runs/demo) or --frame FRAME.pcd --box ...")
    records = canon_records(Path(args.store), args.count)
    if not records:
        raise SystemExit(f"{args.store}: no canon artifacts; run the DAG (nabc data run workflows/demo.toml) first")
    with tempfile.TemporaryDirectory() as tmp:
        for sid, rec_body, rec_garment in records:
            camera = record_camera(rec_body, rec_garment)
            png = Path(tmp) / f"{sid}.png"
            Image.fromarray(parts_as_labels(render_parts(rec_body, rec_garment, camera), "lip")).save(png)
            data = load_image(None, png, labels="lip", intrinsics=K)
            body_points, garment_points = (surface_points(v, f, *sample_surface(v, f, 10000, rng))
                                           for v, f in (rec_body, rec_garment))
            for mode in MODES:
                cfg = FitConfig(clothing=mode == "clothed", steps=dict(zip(("rigid", "body", "clothed"), args.steps)))
                started = time.monotonic()
                run = fit_input(model, body, data, cfg, resolution=args.resolution, refine=args.refine)
                reference = np.concatenate([body_points, garment_points])
                refine_s = run.refined[2]["seconds"] if run.refined is not None else 0.0
                row = {"sample": sid, "seconds": round(time.monotonic() - started - refine_s, 1), **run.metrics,
                       **chamfer_up_to_depth(run.meshes, data, camera, reference, body_points)}
                if run.refined is not None:
                    rb, rg, rep = run.refined
                    refined = SimpleNamespace(body=rb, garment=rg)
                    row["refined"] = {**rep["after"], **chamfer_up_to_depth(refined, data, camera, reference, body_points),
                                      "seconds": rep["seconds"], "offset_cm": rep["offset_cm"]}
                rows[mode].append(row)
                print(json.dumps(row), file=sys.stderr)
                if args.out is not None:
                    write_fit(args.out / sid / mode, data, run.result, run.meshes.body, run.meshes.garment,
                              run.metrics, {"body_only": mode == "body_only", "steps": dict(run.cfg.steps)},
                              refined=run.refined)
    med = lambda rs, k: round(float(np.nanmedian([r[k] for r in rs])), 3)  # noqa: E731
    keys = ("iou_skin", "iou_garment", "silhouette_iou", "chamfer_cm", "body_chamfer_cm", "seconds")
    summary = {m: {k: med(rs, k) for k in keys} for m, rs in rows.items()}
    if args.refine:
        for m, rs in rows.items():
            summary[m]["refined"] = {k: med([r["refined"] for r in rs], k) for k in keys}
    mean = {m: float(np.mean([r["chamfer_cm"] for r in rs])) for m, rs in rows.items()}
    body_mean = {m: float(np.mean([r["body_chamfer_cm"] for r in rs])) for m, rs in rows.items()}
    print(json.dumps({"benchmark": "fit_images", "samples": len(records), "steps": list(args.steps),
                      "refine": args.refine,
                      "camera": {"size": SIZE, "intrinsics": K, "distance_m": DISTANCE}, **summary,
                      "clothed_vs_body": round(mean["clothed"] / mean["body_only"], 3),
                      "body_under_clothes_vs_body": round(body_mean["clothed"] / body_mean["body_only"], 3),
                      "baseline": "body_only"}))


if __name__ == "__main__":
    main()
