"""Trace of one posed garment: when, during the motion and the settle, the cloth passes through
itself or into the body. Writes a trace line every few frames to stderr (self-intersecting pairs
per triangle, vertices inside the posed body, the largest stretch) and prints one JSON line: the
state before and after the collision pass and the gate's verdict. A diagnostic beside the
benchmarks, not one of them: it has no baseline (compare two runs with different settings).

The cell is a coverage cell (`benchmarks/coverage.py`: the same design draw, body and product
defaults); the garment is draped once (the drape stage's two attempts) and cached in --out. The
pose is one attempt at the settings given, no retry: --self-contact as the pose retry has it,
--frames the least motion frames (the motion schedule may add more, see PoseConfig.max_skin_speed),
--mu the cloth's friction on the skin while posing.

    python benchmarks/pose_trace.py --type tshirt --body m_short_thin --pose arms_up --self-contact
    python benchmarks/pose_trace.py --pose sit --self-contact --mu 0.3 --pictures
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import coverage as cov  # noqa: E402  (sets WARP_CACHE_PATH)
import numpy as np  # noqa: E402


def draped(args, body: dict):
    """The cell's garment (cached in --out) and its drape record."""
    from pipeline.dag.keys import rng_for
    from pipeline.patterns import sample_designs
    from pipeline.sim import ClothMesh

    out = Path(args.out)
    stem = out / f"{args.type}_d{args.design:03d}_{args.body}_{args.edge_length:g}"
    if not stem.with_suffix(".npz").exists():
        designs = sample_designs({"types": [args.type], "count": args.design + 1},
                                 rng_for(args.seed, "coverage#designs", args.type))
        box, failed = cov.pattern_box(designs[args.design].to_dict(), body, args.edge_length)
        if failed:
            sys.exit(f"the pattern failed: {failed['reason']}")
        rec, res = cov.drape_with_retry(box, body, cov.sim_configs(False)[0], "cpu")
        if not rec["ok"]:
            sys.exit(f"the drape failed its gate: {rec['reason']}")
        out.mkdir(parents=True, exist_ok=True)
        res.garment.write_npz(stem.with_suffix(".npz"))
        stem.with_suffix(".json").write_text(json.dumps(rec, default=float))
    return ClothMesh.read_npz(stem.with_suffix(".npz")), json.loads(stem.with_suffix(".json").read_text())


def settings(args, drape_rec: dict):
    from pipeline.sim.config import with_self_contact
    from pipeline.sim.stage import with_drape_settings

    cfg = with_drape_settings(cov.sim_configs(False)[1], drape_rec["attempts"][-1]["metrics"])
    d = with_self_contact(cfg.drape) if args.self_contact else cfg.drape
    if args.mu is not None:
        d = dataclasses.replace(d, contact=dataclasses.replace(d.contact, mu=args.mu))
    return dataclasses.replace(cfg, drape=d, frames=args.frames or cfg.frames)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--type", default="tshirt")
    ap.add_argument("--design", type=int, default=0, help="the coverage grid's design index of the type")
    ap.add_argument("--body", default="m_short_thin", help=f"one of {list(cov.BODIES)}")
    ap.add_argument("--pose", default="arms_up")
    ap.add_argument("--frames", type=int, help="least motion frames (default PoseConfig's)")
    ap.add_argument("--self-contact", action="store_true")
    ap.add_argument("--mu", type=float, help="friction on the skin while posing (default the product's)")
    ap.add_argument("--every", type=int, default=10, help="frames between trace lines")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--edge-length", type=float, default=0.01)
    ap.add_argument("--pictures", action="store_true", help="front/back PNGs before and after the collision pass")
    ap.add_argument("--out", default=str(REPO / "runs" / "pose_trace"))
    args = ap.parse_args()

    from model.body.poses import named_pose
    from pipeline.sim import QualityThresholds
    from pipeline.sim.draping import RunState
    from pipeline.sim.motion import interpolate_poses, play_and_settle, skin_under
    from pipeline.sim.posing import _resolve, _schedule, _sim
    from pipeline.sim.quality import garment_metrics, check_quality
    from pipeline.sim.render import write_drape_png
    from pipeline.sim.resolve import inside_body

    body = cov.make_body(args.body)
    garment, drape_rec = draped(args, body)
    cfg = settings(args, drape_rec)
    theta = named_pose(args.pose)
    n, speed = _schedule(skin_under(body["sim"], garment.vertices), body["sim"], np.zeros_like(theta), theta, cfg)
    motion = body["sim"].pose(interpolate_poses(np.zeros_like(theta), theta, n))[0]
    run = RunState([motion.reshape(-1, 3)], cfg.drape.guard)
    sim = _sim([(garment, body["sim"])], cfg, "cpu")
    faces, t0 = len(garment.faces), time.perf_counter()

    def trace(frame: int) -> None:
        if frame % args.every:
            return
        x = sim.positions()[0]
        inside = len(inside_body(x, motion[min(frame, n - 1)], body["shell"])[0])
        m = garment_metrics(garment, motion[min(frame, n - 1)], body["shell"], x=x)
        print(f"frame {frame:4d} ({'motion' if frame < n else 'settle'}) self/F {m['self_intersection_ratio']:.4f} "
              f"inside {inside:4d} max stretch {m['max_stretch']:.2f} [{time.perf_counter() - t0:.0f} s]", file=sys.stderr,
              flush=True)

    xs, end = play_and_settle(sim, run, "pose", [motion], cfg.drape.settle, n + cfg.settle_frames,
                              n + cfg.min_settle_frames, trace)
    keys = ("self_intersection_ratio", "penetrating", "max_depth", "crossing_edges", "max_stretch", "mean_stretch")
    before = garment_metrics(garment, motion[-1], body["shell"], x=xs[0])
    resolved, report = _resolve([garment], xs, [body["sim"]], [motion[-1]], cfg, run, "cpu")
    after = garment_metrics(garment, motion[-1], body["shell"], x=resolved[0])
    ok, reason = check_quality({**after, "settled": end.settled[0] is not None, "failure": run.failure[0],
                                "frames": end.frames[0]}, QualityThresholds())
    if args.pictures:
        stem = Path(args.out) / f"{args.type}_{args.body}_{args.pose}"
        for tag, x in (("before_pass", xs[0]), ("after_pass", resolved[0])):
            write_drape_png(f"{stem}_{tag}.png", motion[-1], body["shell"], x, garment.faces, 512)
    print(json.dumps({"cell": f"{args.type} d{args.design:03d} {args.body}", "pose": args.pose, "ok": ok,
                      "reason": reason, "motion_frames": n, "skin_speed": round(speed, 3),
                      "self_contact": cfg.drape.self_contact.enabled, "mu": cfg.drape.contact.mu,
                      "settled": end.settled[0] is not None, "frames": end.frames[0],
                      "before_pass": {k: before[k] for k in keys}, "after_pass": {k: after[k] for k in keys},
                      "pass": report[0].metrics(), "seconds": round(time.perf_counter() - t0, 1)}, default=float))


if __name__ == "__main__":
    main()
