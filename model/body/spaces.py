"""The parameter spaces of the body: shape ``beta_s``, identity ``beta_i`` and pose ``theta``.

Everything here is data plus validation; no torch model is built on import.

Frames (Anny's native ones): metres, right-handed, Z up, the body faces -Y, so +X is the body's
left. ``.L``/``left_`` is the body's own left (+X side).

- Shape ``beta_s`` (B, 6): the Anny phenotypes in ``SHAPE_LABELS`` order, each in [0, 1];
  the mean shape is all 0.5.
- Identity ``beta_i`` (B, K): head/face local changes, each in [-1, 1] (0 = neutral, +1 = the
  positive Anny target, -1 = the negative one). See ``IDENTITY_LABELS``.
- Pose ``theta`` (B, J, 3): axis-angle (radians) per joint of ``POSE_JOINTS``, each the joint's
  rotation relative to its parent, expressed in world-aligned axes of the rest pose (SMPL
  convention; the zero pose is Anny's rest A-pose, our canonical pose).
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

SHAPE_LABELS: tuple[str, ...] = ("gender", "age", "muscle", "weight", "height", "proportions")
MEAN_SHAPE_VALUE = 0.5

# --- identity --------------------------------------------------------------------------------
# Face/head local changes of Anny (MakeHuman targets). Chosen empirically (see
# tests/model/body/test_identity.py): every target here has an exactly zero displacement (< 1 um)
# on all vertices lower than 1 cm above the base of the neck (the neck01 joint of the mean body).
# The model also masks identity to the head region (the vertices above the base of the neck of
# the mean body, BodyModel.head_vertices) and drops its joint blendshapes, so identity moves no
# other vertex and no joint, in any shape or pose; for the chosen targets the mask removes nothing.
# Excluded because they leak below the neck or move the whole head: chin-height, chin-bones,
# chin-width, head-angle, head-scale-{vert,depth,horiz}, head-trans-*, head-fat, head-age,
# mouth-cupidsbow, mouth-upperlip-middle, all neck-* and measure-neck-* targets; and the lateral
# mouth-trans-out / nose-trans-out, which would break left-right symmetry.
# Sided targets are driven symmetrically: one parameter moves both the l- and r- target, so a
# face stays left-right symmetric.
_SIDED_IDENTITY = (
    "cheek-trans-up", "cheek-volume-incr", "cheek-inner-incr", "cheek-bones-incr",
    "ear-lobe-incr", "ear-shape-round", "ear-trans-forward", "ear-rot-forward", "ear-trans-up",
    "ear-scale-vert-incr", "ear-flap-incr", "ear-shape-triangle", "ear-scale-incr",
    "ear-scale-depth-incr", "ear-wing-incr",
    "eye-corner1-up", "eye-height1-incr", "eye-scale-incr", "eye-push1-out", "eye-eyefold-up",
    "eye-height3-incr", "eye-height2-incr", "eye-bag-incr", "eye-push2-out", "eye-trans-up",
    "eye-bag-height-incr", "eye-epicanthus-out", "eye-eyefold-angle-up", "eye-bag-out",
    "eye-corner2-up", "eye-trans-out",
)
_UNSIDED_IDENTITY = (
    "chin-jaw-drop-incr", "chin-prominent-incr", "chin-cleft-incr", "chin-prognathism-incr",
    "eyebrows-angle-up", "eyebrows-trans-up", "eyebrows-trans-forward",
    "forehead-temple-incr", "forehead-trans-forward", "forehead-scale-vert-incr",
    "forehead-nubian-incr", "head-back-scale-depth-incr",
    "mouth-lowerlip-height-incr", "mouth-scale-horiz-incr", "mouth-laugh-lines-out",
    "mouth-scale-depth-incr", "mouth-lowerlip-volume-incr", "mouth-angles-up",
    "mouth-upperlip-ext-up", "mouth-lowerlip-width-incr", "mouth-trans-forward",
    "mouth-upperlip-width-incr", "mouth-scale-vert-incr", "mouth-dimples-out",
    "mouth-upperlip-height-incr", "mouth-upperlip-volume-incr", "mouth-cupidsbow-width-incr",
    "mouth-lowerlip-ext-up", "mouth-trans-up", "mouth-lowerlip-middle-up",
    "mouth-philtrum-volume-incr",
    "nose-nostrils-angle-up", "nose-flaring-incr", "nose-curve-convex", "nose-scale-depth-incr",
    "nose-scale-vert-incr", "nose-point-width-incr", "nose-scale-horiz-incr", "nose-width1-incr",
    "nose-trans-forward", "nose-trans-up", "nose-hump-incr", "nose-nostrils-width-incr",
    "nose-greek-incr", "nose-point-up", "nose-width2-incr", "nose-width3-incr",
    "nose-septumangle-incr", "nose-base-up", "nose-compression-uncompress", "nose-volume-incr",
)
# Our identity label -> the Anny local-change labels it drives (same value for each).
IDENTITY_ANNY_LABELS: dict[str, tuple[str, ...]] = {
    **{name: (f"l-{name}", f"r-{name}") for name in _SIDED_IDENTITY},
    **{name: (name,) for name in _UNSIDED_IDENTITY},
}
IDENTITY_LABELS: tuple[str, ...] = tuple(IDENTITY_ANNY_LABELS)
IDENTITY_RANGE = (-1.0, 1.0)

# --- pose ------------------------------------------------------------------------------------
# Our body-joint subset, its tree, and the Anny bone each joint is (its head is the joint).
# Anny bones that are not listed (spine05/03, neck02/03, shoulder01, the twist bones upperarm02,
# lowerarm02, upperleg02, lowerleg02, fingers, toes, eyes, pelvis.L/R) stay at rest relative to
# their parent, so their skinning weights fold into the nearest listed ancestor exactly.
_JOINT_TABLE: tuple[tuple[str, str | None, str], ...] = (
    # name,            parent,            anny bone
    ("pelvis",         None,              "root"),
    ("spine1",         "pelvis",          "spine04"),
    ("spine2",         "spine1",          "spine02"),
    ("spine3",         "spine2",          "spine01"),
    ("neck",           "spine3",          "neck01"),
    ("head",           "neck",            "head"),
    ("left_clavicle",  "spine3",          "clavicle.L"),
    ("right_clavicle", "spine3",          "clavicle.R"),
    ("left_shoulder",  "left_clavicle",   "upperarm01.L"),
    ("right_shoulder", "right_clavicle",  "upperarm01.R"),
    ("left_elbow",     "left_shoulder",   "lowerarm01.L"),
    ("right_elbow",    "right_shoulder",  "lowerarm01.R"),
    ("left_wrist",     "left_elbow",      "wrist.L"),
    ("right_wrist",    "right_elbow",     "wrist.R"),
    ("left_hip",       "pelvis",          "upperleg01.L"),
    ("right_hip",      "pelvis",          "upperleg01.R"),
    ("left_knee",      "left_hip",        "lowerleg01.L"),
    ("right_knee",     "right_hip",       "lowerleg01.R"),
    ("left_ankle",     "left_knee",       "foot.L"),
    ("right_ankle",    "right_knee",      "foot.R"),
)
POSE_JOINTS: tuple[str, ...] = tuple(row[0] for row in _JOINT_TABLE)
JOINT_PARENTS: tuple[int, ...] = tuple(
    -1 if row[1] is None else POSE_JOINTS.index(row[1]) for row in _JOINT_TABLE
)
JOINT_ANNY_BONES: dict[str, str] = {row[0]: row[2] for row in _JOINT_TABLE}
# Landmarks of the data alignment (paper: arm-root and thigh-root joints).
ALIGNMENT_JOINTS: tuple[str, ...] = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")

# Rest joints of the mean body (m), for code that must not build the model (BVH retargeting).
# tests/model/body/test_model.py checks them against the model to 1 mm.
MEAN_REST_JOINTS = np.array([
    [0.0, -0.0108, 0.0504], [0.0, 0.0223, 0.1178], [0.0, 0.0076, 0.2612], [0.0, 0.0319, 0.3939],
    [0.0, -0.0075, 0.5597], [0.0, -0.0419, 0.6567], [0.022, -0.0256, 0.493],
    [-0.022, -0.0256, 0.493], [0.1616, -0.0171, 0.4675], [-0.1616, -0.0171, 0.4675],
    [0.3295, -0.0212, 0.2789], [-0.3295, -0.0212, 0.2789], [0.4456, -0.1788, 0.1638],
    [-0.4456, -0.1788, 0.1638], [0.1019, -0.0079, 0.0389], [-0.1019, -0.0079, 0.0389],
    [0.1351, -0.0402, -0.3501], [-0.1351, -0.0402, -0.3501], [0.1766, -0.0039, -0.7486],
    [-0.1766, -0.0039, -0.7486],
])


def joint_index(name: str) -> int:
    """Index of a pose joint by name; ValueError naming the valid joints otherwise."""
    if name not in POSE_JOINTS:
        raise ValueError(f"unknown pose joint {name!r}; valid joints: {', '.join(POSE_JOINTS)}")
    return POSE_JOINTS.index(name)


# --- validation ------------------------------------------------------------------------------
def _as_array(value: Any, name: str) -> np.ndarray:
    """A float64 numpy view of a tensor/array/list, for validation only."""
    if hasattr(value, "detach"):  # torch tensor: validate a detached host copy
        value = value.detach().cpu().numpy()
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric array-like, got {type(value).__name__}") from exc


def _check(value: Any, name: str, shape: tuple, lo: float | None, hi: float | None, fix: str):
    """Shape, finiteness and range checks; ``shape`` uses None for a free batch size."""
    arr = _as_array(value, name)
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("B" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {tuple(arr.shape)}; {fix}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf; {fix}")
    if (lo is not None and (arr < lo).any()) or (hi is not None and (arr > hi).any()):
        raise ValueError(
            f"{name} must lie in [{lo}, {hi}], got values in [{arr.min():.4g}, {arr.max():.4g}]; "
            f"{fix}")
    return arr


def validate_beta_s(beta_s: Any) -> np.ndarray:
    """Check a shape batch (B, 6) in [0, 1]; returns it as float64 numpy (B, 6)."""
    return _check(beta_s, "beta_s", (None, len(SHAPE_LABELS)), 0.0, 1.0,
                  f"pass (B, {len(SHAPE_LABELS)}) phenotypes {SHAPE_LABELS} in [0, 1] "
                  "(0.5 = mean), e.g. shape_vector({'height': 0.7})[None]")


def validate_beta_i(beta_i: Any) -> np.ndarray:
    """Check an identity batch (B, K) in [-1, 1]; returns float64 numpy (B, K)."""
    return _check(beta_i, "beta_i", (None, len(IDENTITY_LABELS)), *IDENTITY_RANGE,
                  f"pass (B, {len(IDENTITY_LABELS)}) values in [-1, 1] in IDENTITY_LABELS order "
                  "(0 = neutral), e.g. identity_vector({'nose-volume-incr': 0.5})[None]")


def validate_theta(theta: Any) -> np.ndarray:
    """Check a pose batch (B, J, 3) of finite axis-angles (radians); returns float64 numpy."""
    return _check(theta, "theta", (None, len(POSE_JOINTS), 3), None, None,
                  f"pass (B, {len(POSE_JOINTS)}, 3) axis-angles in radians in POSE_JOINTS "
                  "order, e.g. poses.named_pose('t_pose')[None]")


def validate_batch(**sizes: int | None) -> int:
    """The common batch size of several inputs; batch-1 inputs broadcast. None = absent."""
    present = {k: v for k, v in sizes.items() if v is not None}
    batch = max(present.values(), default=1)
    bad = {k: v for k, v in present.items() if v not in (1, batch)}
    if bad:
        raise ValueError(f"batch sizes disagree: {present}; give every input the same batch "
                         "size B, or 1 to broadcast it")
    return batch


def _vector_from_dict(values: Mapping[str, float], labels: tuple[str, ...], default: float,
                      name: str) -> np.ndarray:
    unknown = sorted(set(values) - set(labels))
    if unknown:
        raise ValueError(f"unknown {name} label(s) {unknown}; valid labels: {', '.join(labels)}")
    return np.array([float(values.get(label, default)) for label in labels])


def shape_vector(values: Mapping[str, float] | None = None) -> np.ndarray:
    """beta_s (6,) from a {label: value} dict; missing labels take the mean 0.5."""
    vec = _vector_from_dict(values or {}, SHAPE_LABELS, MEAN_SHAPE_VALUE, "shape")
    validate_beta_s(vec[None])
    return vec


def identity_vector(values: Mapping[str, float] | None = None) -> np.ndarray:
    """beta_i (K,) from a {label: value} dict; missing labels are neutral (0)."""
    vec = _vector_from_dict(values or {}, IDENTITY_LABELS, 0.0, "identity")
    validate_beta_i(vec[None])
    return vec


def sample_shapes(rng: np.random.Generator, n: int,
                  ranges: Mapping[str, tuple[float, float]] | None = None) -> np.ndarray:
    """n shapes (n, 6), uniform per phenotype in [0, 1] or in the given {label: (lo, hi)}.

    Anny's age anchors: 0 = baby, 1/3 = child, 2/3 = young adult, 1 = old; so an adult-only set
    wants e.g. ranges={"age": (0.6, 1.0)}.
    """
    _check_rng(rng)
    ranges = dict(ranges or {})
    unknown = sorted(set(ranges) - set(SHAPE_LABELS))
    if unknown:
        raise ValueError(f"unknown shape label(s) {unknown} in ranges; valid: {SHAPE_LABELS}")
    lo, hi = np.array([ranges.get(label, (0.0, 1.0)) for label in SHAPE_LABELS], float).T
    if (lo < 0).any() or (hi > 1).any() or (lo > hi).any():
        raise ValueError(f"shape ranges must satisfy 0 <= lo <= hi <= 1, got {ranges}")
    return rng.uniform(lo, hi, size=(int(n), len(SHAPE_LABELS)))


def sample_identities(rng: np.random.Generator, n: int, scale: float = 0.5) -> np.ndarray:
    """n identities (n, K), uniform in [-scale, scale] per label."""
    _check_rng(rng)
    if not 0.0 <= scale <= 1.0:
        raise ValueError(f"scale must lie in [0, 1], got {scale}")
    return rng.uniform(-scale, scale, size=(int(n), len(IDENTITY_LABELS)))


def _check_rng(rng: Any) -> None:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (e.g. np.random.default_rng(seed))"
                         f", got {type(rng).__name__}")
