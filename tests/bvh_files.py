"""The tests' CMU-style BVH writer: the public cgspeed conversion's 31-joint skeleton (Y up, its own
units with the hips ~17 high, 120 fps, Zrotation Yrotation Xrotation channels, a zero-length Neck on
Spine1), written with offsets of the conversion's sizes and driven by a few frames of motion. No
real capture is downloaded."""
from __future__ import annotations

import numpy as np


def _leg(s, side, up, thigh, shank, toe, toe_end):
    return [(f"{s}HipJoint", "Hips", (0, 0, 0), None), (f"{side}UpLeg", f"{s}HipJoint", up, None),
            (f"{side}Leg", f"{side}UpLeg", thigh, None), (f"{side}Foot", f"{side}Leg", shank, None),
            (f"{side}ToeBase", f"{side}Foot", toe, toe_end)]


def _arm(side, s, arm, fore, hand, index, index_end, thumb_end):
    return [(f"{side}Shoulder", "Spine1", (0, 0, 0), None), (f"{side}Arm", f"{side}Shoulder", arm, None),
            (f"{side}ForeArm", f"{side}Arm", fore, None), (f"{side}Hand", f"{side}ForeArm", hand, None),
            (f"{side}FingerBase", f"{side}Hand", (0, 0, 0), None),
            (f"{side}HandIndex1", f"{side}FingerBase", index, index_end),
            (f"{s}Thumb", f"{side}Hand", (0, 0, 0), thumb_end)]


# (name, parent, OFFSET, End Site OFFSET or None), depth first: the cgspeed hierarchy.
CMU_SKELETON = [
    ("Hips", None, (0, 0, 0), None),
    *_leg("L", "Left", (1.65674, -1.80282, 0.62477), (2.5972, -7.13576, 0), (2.49236, -6.8477, 0),
          (0.19704, -0.54136, 2.14581), (0, 0, 1.11249)),
    *_leg("R", "Right", (-1.6107, -1.80282, 0.62476), (-2.59502, -7.12977, 0), (-2.4678, -6.78024, 0),
          (-0.23024, -0.63258, 2.13368), (0, 0, 1.11569)),
    ("LowerBack", "Hips", (0, 0, 0), None), ("Spine", "LowerBack", (0.01961, 2.0545, -0.14112), None),
    ("Spine1", "Spine", (0.01021, 2.06436, -0.05923), None), ("Neck", "Spine1", (0, 0, 0), None),
    ("Neck1", "Neck", (0.00713, 1.56711, 0.14968), None), ("Head", "Neck1", (0.03429, 1.56041, -0.10006), (0, 1.6, 0)),
    *_arm("Left", "L", (3.54205, 0.90436, -0.17364), (4.86513, 0, 0), (3.35554, 0, 0), (0.66117, 0, 0),
          (0.53306, 0, 0), (0.5412, 0, 0.5412)),
    *_arm("Right", "R", (-3.49802, 0.75994, -0.32616), (-5.02649, 0, 0), (-3.36431, 0, 0), (-0.73041, 0, 0),
          (-0.58981, 0, 0), (-0.59753, 0, 0.59753)),
]
CMU_NAMES = [row[0] for row in CMU_SKELETON]
STANDING_HIPS = 17.2  # units: the straight legs (1.8 + 7.6 + 7.3) and the foot below the ankle


def write_cmu(path, rotations: dict[str, np.ndarray], root: np.ndarray, fps: float = 120.0):
    """Write a CMU-style clip: rotations {joint: (N, 3) degrees (Z, Y, X) as the channels are
    listed}, other joints at 0; root (N, 3) Hips position (BVH units)."""
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        name, parent, offset, end = CMU_SKELETON[j]
        pad = "\t" * depth
        channels = (["Xposition", "Yposition", "Zposition"] if parent is None else []) + [
            "Zrotation", "Yrotation", "Xrotation"]
        lines.extend([f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}", pad + "{",
                      f"{pad}\tOFFSET " + " ".join(f"{x:.5f}" for x in offset),
                      f"{pad}\tCHANNELS {len(channels)} " + " ".join(channels)])
        for k, row in enumerate(CMU_SKELETON):
            if row[1] == name:
                emit(k, depth + 1)
        if end is not None:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET " + " ".join(f"{x:.5f}" for x in end),
                          f"{pad}\t}}"])
        lines.append(pad + "}")

    emit(0, 0)
    n = len(root)
    motion = np.concatenate([root] + [rotations.get(name, np.zeros((n, 3))) for name in CMU_NAMES], axis=1)
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {1 / fps:.6f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in motion]
    path.write_text("\n".join(lines) + "\n")
    return path


def standing(n: int) -> dict[str, np.ndarray]:
    """Legs straight down (the rest splays them 20 deg), feet flat, arms hanging at the sides."""
    frame = {"LeftUpLeg": (-20, 0, 0), "RightUpLeg": (20, 0, 0), "LeftFoot": (20, 0, 0),
             "RightFoot": (-20, 0, 0), "LeftArm": (-88, 0, 0), "RightArm": (88, 0, 0)}
    return {name: np.tile(np.asarray(v, float), (n, 1)) for name, v in frame.items()}


def walk(n: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """One gait cycle of n frames: hips +-25 deg, knees 0-40, ankles +-10, arms swinging +-20
    at the sides with the elbows bent 20, the spine turning +-5, the hips bobbing and advancing."""
    phase = 2 * np.pi * np.arange(n) / n
    s, c, z = np.sin(phase), np.cos(phase), np.zeros(n)
    rotations = standing(n)
    for side, sign in (("Left", 1), ("Right", -1)):
        rotations[f"{side}UpLeg"][:, 2] = -25 * sign * s  # BVH X < 0 swings the leg forward
        rotations[f"{side}Leg"] = np.stack([z, z, 20 * (1 + sign * c)], axis=1)
        rotations[f"{side}Foot"][:, 2] = 10 * sign * s
        rotations[f"{side}Arm"][:, 1] = -20 * s  # opposite to the leg on the same side
        rotations[f"{side}ForeArm"] = np.stack([z, -20 * sign + z, z], axis=1)
    rotations["LowerBack"] = np.stack([z, 5 * s, 3 + z], axis=1)
    rotations["Neck1"] = np.stack([z, -3 * s, 2 * c], axis=1)
    root = np.stack([z, STANDING_HIPS + 0.3 * np.cos(2 * phase), 1.2 * np.arange(n)], axis=1)
    return rotations, root
