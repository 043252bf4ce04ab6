"""Benchmark of canonicalisation: prints one JSON line.

One sample as the `canon` stage sees it: a long-sleeve shirt (a welded box mesh, --edge metres) on
a heavy Anny body, posed by LBS at the four named poses; `canonicalise_sample` transfers the weights
(robust: closest point where distance and normal agree, harmonic inpainting, the pattern's part
mask), unposes every pose, aligns to the mean body and moves the garment to the mean shape.

Figures (medians of --repeats, interleaved with the baseline): seconds per sample and per step,
and the named baseline `nearest_vertex_weights` (each garment vertex copies its nearest body
vertex's weights, the usual shortcut) on the same garment: its time, and for both methods the
sleeve vertices whose heaviest joint is not on their own arm (`sleeve_misweighted`; widened
sleeves, 1.6x, make the underside nearer the torso). Also the worst round-trip error (m).

    python benchmarks/canon.py [--edge 0.015] [--repeats 3]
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

import numpy as np  # noqa: E402
import torch  # noqa: E402


def _setup(edge: float):
    from model.body import BodyModel
    from model.body.measure import measure
    from model.body.poses import POSE_NAMES, named_pose
    from pipeline.canon import Body, Garment
    from pipeline.canon.meshops import weld
    from pipeline.canon.weights import part_mask
    from pipeline.patterns import (BoxMeshConfig, build_box_mesh, build_pattern, design_from_dict,
                                   landmarks_from_joints)

    model = BodyModel(dtype=torch.float64)
    heavy = np.array([[0.8, 0.6, 0.6, 0.8, 0.7, 0.5]])

    def body(beta) -> Body:
        r = model.rest(beta)
        return Body(vertices=r.rest_vertices[0].numpy(), faces=np.asarray(model.shell_faces, np.int64),
                    weights=model.skin_weights.numpy(), joints=r.rest_joints[0].numpy())

    b, mean = body(heavy), body(np.full((1, 6), 0.5))
    pattern = build_pattern(design_from_dict({"type": "longsleeve"}),
                            measure(b.vertices, model.faces, b.joints))
    box = build_box_mesh(pattern, b.vertices, b.faces, landmarks_from_joints(model.joint_names, b.joints),
                         BoxMeshConfig(edge_length=edge))
    v, f, mapping = weld(box.vertices, box.faces, box.stitch_pairs)
    panel = np.zeros(len(v), np.int64)
    panel[mapping] = box.panel_id
    frames = [p.placement.frame for p in pattern.panels]
    on_arm = np.isin(np.array(frames)[panel], ["arm_l", "arm_r"])
    # Widen the sleeves about their arm's bone axis so the underside nears the torso.
    v = v.copy()
    for side, chain in (("arm_l", ("left_shoulder", "left_wrist")), ("arm_r", ("right_shoulder", "right_wrist"))):
        sel = np.array(frames)[panel] == side
        a, c = (b.joints[model.joint_names.index(n)] for n in chain)
        axis = (c - a) / np.linalg.norm(c - a)
        rel = v[sel] - a
        along = rel @ axis
        v[sel] = a + along[:, None] * axis + 1.6 * (rel - along[:, None] * axis)
    thetas = np.stack([named_pose(p) for p in POSE_NAMES])
    with torch.no_grad():
        out = model.forward(np.repeat(heavy, len(thetas), 0), None, thetas)
    transforms = out.transforms.numpy()
    from pipeline.canon import pose_points, transfer_weights

    w = transfer_weights(v, f, b.vertices, b.faces, b.weights)  # the poses' "simulated" garments
    posed = np.stack([pose_points(v, w.weights, t) for t in transforms])
    allowed = part_mask(frames, panel, model.joint_names)
    arm_chain = {"arm_l": [model.joint_names.index(n) for n in ("left_clavicle", "left_shoulder", "left_elbow",
                                                                "left_wrist")],
                 "arm_r": [model.joint_names.index(n) for n in ("right_clavicle", "right_shoulder", "right_elbow",
                                                                "right_wrist")]}
    return dict(body=b, mean=mean, garment=Garment(vertices=v, faces=f), posed=posed, transforms=transforms,
                allowed=allowed, on_arm=on_arm, panel_frame=np.array(frames)[panel], arm_chain=arm_chain)


def _misweighted(s: dict, weights: np.ndarray) -> int:
    top = weights.argmax(1)
    bad = 0
    for side, chain in s["arm_chain"].items():
        sel = s["panel_frame"] == side
        bad += int((~np.isin(top[sel], chain)).sum())
    return bad


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edge", type=float, default=0.015)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)  # as the DAG's workers

    from pipeline.canon import canonicalise_sample, nearest_vertex_weights

    s = _setup(args.edge)
    g, b = s["garment"], s["body"]
    out = {}

    def ours():
        out["res"] = canonicalise_sample(b, g, s["posed"], s["transforms"], s["mean"], allowed=s["allowed"])

    def nearest():
        out["nearest"] = nearest_vertex_weights(g.vertices, b.vertices, b.weights)

    times = {"ours": [], "nearest": []}
    ours(), nearest()  # warm-up: warp kernels, first allocations
    for _ in range(args.repeats):
        for k, fn in (("ours", ours), ("nearest", nearest)):
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    res = out["res"]
    med = {k: statistics.median(v) for k, v in times.items()}
    print(json.dumps({
        "benchmark": "canon", "machine": platform.machine(), "cpu_count": __import__("os").cpu_count(),
        "garment_vertices": int(len(g.vertices)), "poses": int(len(s["posed"])),
        "seconds_per_sample": round(med["ours"], 3), "baseline": "nearest_vertex_weights",
        "baseline_weights_seconds": round(med["nearest"], 4),
        "sleeve_vertices": int(s["on_arm"].sum()),
        "sleeve_misweighted": _misweighted(s, res.weights.weights),
        "baseline_sleeve_misweighted": _misweighted(s, out["nearest"]),
        "round_trip_max_m": max(m.round_trip_max for m in res.metrics),
        "flipped_max": max(m.flipped_vs_rest for m in res.metrics),
        "mean_shape_pushed": res.mean_shape.metrics["pushed"]}))


if __name__ == "__main__":
    main()
