"""Benchmark of fitting scans (`nabc model fit`'s optimiser): prints one JSON line.

Scans are made from a shard dataset's pose records (posed clothed bodies; the held-out ones
first, when the dataset has a split): each record's posed surface points, written as a third
party would (centimetres, Y up), with 2 mm of noise and three 5 cm holes, read back through
`model.fit.load_scan` and fitted twice with the same step budget: with the clothing space and
with the body alone (the named baseline). Metrics against the clean posed points (the ground
truth): chamfer GT-to-fit and fit-to-GT (cm), their mean, F-score at 1 cm; seconds per fit.
Medians over the samples; `clothed_vs_body` is the ratio of the mean chamfers (issue 17's target:
<= 0.5).

    python benchmarks/fit.py MODEL DATASET [--count 4] [--steps 40 60 60] [--resolution 64] [--device cpu]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def scan_records(dataset: Path, count: int) -> list[tuple[str, np.ndarray]]:
    """(sample id, posed points (N, 3) m) of up to `count` pose records, held-out ones first."""
    from core.shards.index import read_index
    from core.shards.shard import open_shard

    index = read_index(dataset)
    held = {label: set(v) for label, v in index.held_out.items()}
    out = []
    for entry in index.kinds["pose"].shards:
        shard = open_shard(dataset, entry, "pose")
        for i, sid in enumerate(entry.samples):
            names = {k: index.label_name(k, c) for k, c in shard.labels(i).items()}
            is_held = any(n in held.get(k, ()) for k, n in names.items() if n)
            out.append((not is_held, sid, np.array(shard.record(i)["posed"], np.float64)))
    return [(sid, p) for _, sid, p in sorted(out, key=lambda t: (t[0], t[1]))][:count]


def as_foreign_scan(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Our points -> centimetres, Y up (x, z, -y), 2 mm noise, three 5 cm holes."""
    keep = np.ones(len(points), bool)
    for c in points[rng.choice(len(points), 3, replace=False)]:
        keep &= np.linalg.norm(points - c, axis=1) > 0.05
    p = points[keep] + rng.normal(scale=0.002, size=(int(keep.sum()), 3))
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], 1) * 100.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("dataset")
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--steps", type=int, nargs=3, default=(40, 60, 60), metavar=("RIGID", "BODY", "CLOTHED"))
    ap.add_argument("--resolution", type=int, default=64, help="extraction grid of the fitted meshes")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()

    import torch

    from model.body import BodyModel
    from model.eval.metrics import surface_metrics
    from model.fit import load_scan
    from model.fit.optimise import FitConfig, fit_meshes, fit_points
    from model.fit.outputs import union
    from model.train.checkpoint import load_model

    torch.set_num_threads(args.threads)
    model, body = load_model(args.model), BodyModel()
    rng = np.random.default_rng(0)
    rows = {"clothed": [], "body_only": []}
    with tempfile.TemporaryDirectory() as tmp:
        for sid, gt in scan_records(Path(args.dataset), args.count):
            path = Path(tmp) / "scan.npy"
            np.save(path, as_foreign_scan(gt, rng))
            data = load_scan(path, facing="+z")  # the record's facing (-Y ours) in the Y-up file
            # the loader re-centres the scan (a first placement guess): the same map takes the
            # clean ground truth (in the file's units and axes) into the fit's frame
            gt_file = np.stack([gt[:, 0], gt[:, 2], -gt[:, 1]], 1) * 100.0
            gt_here = gt_file @ data.to_ours[:3, :3].T + data.to_ours[:3, 3]
            for mode in rows:
                started = time.monotonic()
                cfg = FitConfig(clothing=mode == "clothed", steps=dict(zip(("rigid", "body", "clothed"), args.steps)))
                res = fit_points(model, body, data.points, cfg)
                fit = fit_meshes(model, body, res, args.resolution, clothing=mode == "clothed")
                m = surface_metrics(*union([fit.body, fit.garment]), gt_here, None)
                rows[mode].append({"sample": sid, "seconds": time.monotonic() - started, **m})
    med = lambda mode, k: float(np.median([r[k] for r in rows[mode]]))  # noqa: E731
    out = {"benchmark": "fit", "device": "cpu", "samples": len(rows["clothed"]), "steps": list(args.steps),
           "resolution": args.resolution}
    for mode in rows:
        out[mode] = {"gt_to_fit_cm": round(med(mode, "ref_to_pred_cm"), 3), "fit_to_gt_cm": round(med(mode, "pred_to_ref_cm"), 3),
                     "chamfer_cm": round(med(mode, "chamfer_cm"), 3), "f_score": round(med(mode, "f_score"), 3),
                     "seconds_per_fit": round(med(mode, "seconds"), 1)}
    out["clothed_vs_body"] = round(out["clothed"]["chamfer_cm"] / max(out["body_only"]["chamfer_cm"], 1e-9), 3)
    out["per_sample"] = {mode: [{"sample": r["sample"], "chamfer_cm": round(r["chamfer_cm"], 3)} for r in rs]
                         for mode, rs in rows.items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
