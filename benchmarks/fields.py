"""Benchmark of the SDF and UDF samplers: prints one JSON line.

Figures (medians of repeats, interleaved with the baseline so both see the same machine load):
points per second of our signed distance (`SignedDistanceField`: structures built per body, then
the query) and unsigned distance (`UnsignedDistanceField`) against
`igl.signed_distance(points, V, F, sign_type=SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)` on the
same body (the Anny mean body's skin shell, 26,692 triangles) and the same points (the DESIGN
SDF mix scaled to --points: 47% at sigma 5 mm, 47% at 3 cm, 6% uniform), and their ratio
`speedup_vs_igl`; the unsigned one also against igl's unsigned `point_mesh_squared_distance`.
Our timings include building the structures (once per body in a sampler); query-only figures
are reported too, and the whole samplers (`identity_sdf_samples` on that mix, `clothing_udf_samples`
on the DrapeNet mix scaled to --points, whose surface third needs no query) on the body, with
numpy's host-drawn points (the samplers' baseline) and with ``on_device`` (points drawn on the
query device, `pipeline.fields.device_mix`). Checks in the same run: sign agreement with igl and the largest distance
difference to |P - C| of igl's closest points (igl's FWN signed distance is (1 - 2w) d, not d).

    python benchmarks/fields.py [--points 200000] [--repeats 5] [--device cpu] [--threads 0]
                                [--torch-threads 1]

--torch-threads 1 mirrors the DAG's CPU workers (OMP_NUM_THREADS=1); the heavy work runs in
Warp kernels on --threads OS threads (0: all cores), as igl uses all cores.
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import igl  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from pipeline.fields.mixes import SdfMix, UdfMix, mix_points  # noqa: E402
from pipeline.fields.query import available_cores  # noqa: E402
from pipeline.fields.samples import clothing_udf_samples, identity_sdf_samples  # noqa: E402
from pipeline.fields.sdf import SignedDistanceField  # noqa: E402
from pipeline.fields.udf import UnsignedDistanceField  # noqa: E402


def _interleaved(fns: dict, repeats: int) -> dict:
    """Median seconds of each callable, run round-robin so that load changes hit all alike."""
    times = {k: [] for k in fns}
    for k, fn in fns.items():  # warm-up (kernel loading, first-call allocations)
        fn()
    for _ in range(repeats):
        for k, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - start)
    return {k: statistics.median(v) for k, v in times.items()}


def _mesh(path: str) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark body: the Anny mean body's skin shell, or the mesh in an .npz."""
    if path:
        with np.load(path) as z:
            return np.asarray(z["vertices"], np.float64), np.asarray(z["faces"], np.int64)
    from model.body import BodyModel

    body = BodyModel()
    v = body.mean_body().rest_vertices[0].double().cpu().numpy()
    return v, np.ascontiguousarray(body.shell_faces, np.int64)


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=0, help="CPU threads of our queries (0: all cores)")
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--mesh", default="", help="an .npz with vertices (V, 3) and faces (F, 3) instead of the "
                                             "Anny mean body (for machines without anny)")
    return ap.parse_args()


def _timed(v, f, pts, args, device) -> tuple[dict, SignedDistanceField, UnsignedDistanceField]:
    """Median seconds of the baselines and ours (with and without building the structures)."""
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    pts_dev = torch.as_tensor(pts, device=device)
    kw = dict(device=device, threads=args.threads or available_cores())
    sdf_field, udf_field = SignedDistanceField(v, f, **kw), UnsignedDistanceField(v, f, **kw)
    rng = np.random.default_rng(1)
    udf_mix = UdfMix(surface_count=args.points // 3, near_counts=(args.points // 3, args.points // 4,
                                                                  args.points // 30),
                     uniform_count=args.points - args.points // 3 * 2 - args.points // 4 - args.points // 30)
    fns = {
        "igl_fwn": lambda: igl.signed_distance(pts, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER),
        "igl_unsigned": lambda: igl.point_mesh_squared_distance(pts, v, f),
        "sdf": lambda: (SignedDistanceField(v, f, **kw)(pts_dev), sync()),
        "udf": lambda: (UnsignedDistanceField(v, f, **kw)(pts_dev), sync()),
        "sdf_query": lambda: (sdf_field(pts_dev), sync()),
        "udf_query": lambda: (udf_field(pts_dev), sync()),
        # whole samplers: point generation + fields, per body / garment
        "sdf_sampler": lambda: identity_sdf_samples(v, f, rng, _sdf_mix(args.points), **kw),
        "udf_sampler": lambda: clothing_udf_samples(v, f, rng, udf_mix, **kw),
        # the same with the points drawn on the query device (pipeline.fields.device_mix)
        "sdf_sampler_on_device": lambda: identity_sdf_samples(v, f, rng, _sdf_mix(args.points), on_device=True, **kw),
        "udf_sampler_on_device": lambda: clothing_udf_samples(v, f, rng, udf_mix, on_device=True, **kw),
    }
    return _interleaved(fns, args.repeats), sdf_field, udf_field


def _sdf_mix(points: int) -> SdfMix:
    n_near = round(points * 0.47)
    return SdfMix(near_counts=(n_near, n_near), uniform_count=points - 2 * n_near)


def _agreement(v, f, pts, sdf_field, udf_field, device) -> dict:
    s_ref, _, c_ref, _ = igl.signed_distance(pts, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)
    d_ref = np.linalg.norm(pts - c_ref, axis=1)  # igl's S is (1 - 2w) d: compare with |P - C|
    pts_dev = torch.as_tensor(pts, device=device)
    ours = sdf_field(pts_dev).sdf.cpu().numpy()
    udf = udf_field(pts_dev).udf.cpu().numpy()
    return {"sign_agreement": float(np.mean(np.sign(ours) == np.sign(s_ref))),
            "max_abs_distance_error_m": float(np.abs(np.abs(ours) - d_ref).max()),
            "max_abs_udf_error_m": float(np.abs(udf - np.minimum(d_ref, udf_field.clip)).max()),
            "suspect_triangles": int(sdf_field.suspect.sum())}


def main() -> None:
    args = _args()
    torch.set_num_threads(args.torch_threads)
    device = torch.device(args.device)
    v, f = _mesh(args.mesh)
    pts = mix_points(v, f, _sdf_mix(args.points), np.random.default_rng(0)).points
    t, sdf_field, udf_field = _timed(v, f, pts, args, device)
    n = len(pts)
    print(json.dumps({
        "benchmark": "fields", "device": str(device), "cpu": platform.processor() or platform.machine(),
        "gpu": torch.cuda.get_device_name(device) if device.type == "cuda" else None,
        "points": n, "triangles": int(len(f)), "repeats": args.repeats,
        "threads": sdf_field.query.threads, "torch_threads": args.torch_threads,
        "backend": sdf_field.query.backend, "sign": sdf_field.sign.method,
        **{f"{k}_points_per_s": round(n / t[k]) for k in t},
        "speedup_vs_igl": round(t["igl_fwn"] / t["sdf"], 2),
        "udf_speedup_vs_igl": round(t["igl_fwn"] / t["udf"], 2),
        "udf_speedup_vs_igl_unsigned": round(t["igl_unsigned"] / t["udf"], 2),
        "sdf_sampler_on_device_vs_host_points": round(t["sdf_sampler"] / t["sdf_sampler_on_device"], 2),
        "udf_sampler_on_device_vs_host_points": round(t["udf_sampler"] / t["udf_sampler_on_device"], 2),
        **_agreement(v, f, pts, sdf_field, udf_field, device),
        "median_s": {k: round(x, 4) for k, x in t.items()},
    }))


if __name__ == "__main__":
    main()
