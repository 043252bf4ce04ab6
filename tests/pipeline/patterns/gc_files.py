"""GarmentCode test files written here: our own patterns exported in GarmentCode's frame (cm,
Y up, soles at 0) and perturbed the way real files differ from ours, plus a hand-written
2021-template style T-shirt. Every perturbation keeps the garment the same in 3-D."""
from __future__ import annotations

import copy

import numpy as np

from pipeline.patterns import build_pattern, nominal_landmarks, to_garmentcode
from pipeline.patterns.gc_import import gc_rotation_to_matrix, matrix_to_gc_rotation


def gc_spec(design, measurements) -> dict:
    """Pure GarmentCode export (no extension block) on a nominal body standing on y = 0."""
    p = build_pattern(design, measurements)
    return to_garmentcode(p, nominal_landmarks(measurements), extension=False)


def mirror_panel(spec: dict, name: str) -> None:
    """GarmentCode's way of writing a back panel: the outline mirrored (x -> -x, so clockwise) and
    the rotation turned 180 deg about the panel's y axis, so every 3-D point stays put."""
    p = spec["pattern"]["panels"][name]
    p["vertices"] = [[-x, y] for x, y in p["vertices"]]
    for e in p["edges"]:
        c = e.get("curvature")
        if c and c["type"] in ("quadratic", "cubic"):
            c["params"] = [[t, -s] for t, s in c["params"]]  # mirroring flips the across side
        elif c and c["type"] == "circle":
            c["params"][2] = int(not c["params"][2])
    R = gc_rotation_to_matrix(p["rotation"]) @ np.diag([-1.0, 1.0, -1.0])
    p["rotation"] = matrix_to_gc_rotation(R).tolist()


def reverse_panel(spec: dict, name: str) -> None:
    """Trace a panel's loop the other way in place (edge k keeps its index, its endpoints swap),
    which makes it clockwise; seams with one reversed side flip their right_wrong flag so the same
    3-D corners still meet."""
    p = spec["pattern"]["panels"][name]
    for e in p["edges"]:
        e["endpoints"] = e["endpoints"][::-1]
        c = e.get("curvature")
        if c and c["type"] in ("quadratic", "cubic"):
            c["params"] = [[1 - t, -s] for t, s in c["params"]][::-1]
        elif c and c["type"] == "circle":
            c["params"][2] = int(not c["params"][2])
    out = []
    for st in spec["pattern"]["stitches"]:
        a, b, flag = st[0], st[1], st[2] if len(st) > 2 else None
        if (a["panel"] == name) != (b["panel"] == name):
            flag = None if flag else "right_wrong"
        out.append([a, b] + ([flag] if flag else []))
    spec["pattern"]["stitches"] = out


def split_edge(spec: dict, name: str, edge: int, tiny_cm: float) -> None:
    """Split a straight edge `tiny_cm` before its end; the new sub-millimetre edge is appended at
    the end of the edge list, so no stitch reference changes."""
    p = spec["pattern"]["panels"][name]
    e = p["edges"][edge]
    assert "curvature" not in e
    a, b = e["endpoints"]
    pa, pb = np.array(p["vertices"][a]), np.array(p["vertices"][b])
    p["vertices"].append((pb - tiny_cm * (pb - pa) / np.linalg.norm(pb - pa)).tolist())
    new = len(p["vertices"]) - 1
    e["endpoints"] = [a, new]
    p["edges"].append({"endpoints": [new, b], **({"label": e["label"]} if "label" in e else {})})


def stretch_edge(spec: dict, name: str, edge: int, factor: float) -> None:
    """Make a straight edge `factor` times longer by moving its lower end down along it (the
    neighbouring edge there, e.g. the hem, follows)."""
    p = spec["pattern"]["panels"][name]
    a, b = p["edges"][edge]["endpoints"]
    low, high = (a, b) if p["vertices"][a][1] < p["vertices"][b][1] else (b, a)
    pl, ph = np.array(p["vertices"][low]), np.array(p["vertices"][high])
    p["vertices"][low] = (ph + factor * (pl - ph)).tolist()


def template_2021_tee() -> dict:
    """A 2021-dataset style T-shirt written by hand: cm, no units key, [x, y] curvature, from/to
    stitches, the SMPL-style frame of those templates (soles near y = -112 cm, shoulders near
    y = 27), T-pose sleeves, back panels with rotation 0 traced clockwise (as the dataset does),
    right sleeves mirrored copies of the left ones."""
    front = [[-25, -62], [25, -62], [25, -20], [18, 0], [7, 2], [-7, 2], [-18, 0], [-25, -20]]
    loop = lambda n: [{"endpoints": [i, (i + 1) % n]} for i in range(n)]
    fe = loop(8)
    fe[4]["curvature"] = [0.5, 0.25]          # the neck scoops down (left of the -x running edge)
    back_e = [{"endpoints": [(i + 1) % 8, i]} for i in range(8)]   # the same corners, clockwise
    back_e[4]["curvature"] = [0.5, -0.1]
    sleeve = [[7, -20], [27, -16], [27, 2], [0, 0]]  # underarm, cuff, top, cap (meets the armhole)
    panels = {"front": {"vertices": front, "edges": fe, "translation": [0, 27, 16], "rotation": [0, 0, 0]},
              "back": {"vertices": copy.deepcopy(front), "edges": back_e, "translation": [0, 27, -16],
                       "rotation": [0, 0, 0]},
              "lfsleeve": {"vertices": sleeve, "edges": loop(4), "translation": [18, 27, 9], "rotation": [0, 0, 0]},
              "lbsleeve": {"vertices": copy.deepcopy(sleeve), "edges": [{"endpoints": [(i + 1) % 4, i]} for i in range(4)],
                           "translation": [18, 27, -9], "rotation": [0, 0, 0]}}
    for side in ("f", "b"):  # right sleeves: mirrored, loop reversed so the cap still runs shoulder-first
        left = panels[f"l{side}sleeve"]
        panels[f"r{side}sleeve"] = {"vertices": [[-x, y] for x, y in left["vertices"]],
                                    "edges": [{"endpoints": e["endpoints"][::-1]} for e in left["edges"]],
                                    "translation": [-18, 27, left["translation"][2]], "rotation": [0, 0, 0]}
    seam = lambda a, i, b, j: {"from": {"panel": a, "edge": i}, "to": {"panel": b, "edge": j}}
    stitches = [seam("front", 1, "back", 1), seam("front", 7, "back", 7),      # side seams
                seam("front", 3, "back", 3), seam("front", 5, "back", 5)]      # shoulders
    for s, arm_f, arm_b in (("l", 2, 2), ("r", 6, 6)):
        stitches += [seam("front", arm_f, f"{s}fsleeve", 3), seam("back", arm_b, f"{s}bsleeve", 3),
                     seam(f"{s}fsleeve", 0, f"{s}bsleeve", 0), seam(f"{s}fsleeve", 2, f"{s}bsleeve", 2)]
    return {"properties": {"curvature_coords": "relative", "normalize_panel_translation": False},
            "pattern": {"panels": panels, "stitches": stitches},
            "parameters": {}, "parameter_order": []}
