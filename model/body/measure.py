"""Body measurements from the mesh, in metres.

The body must be in the canonical pose (rest A-pose, upright, Z up) with its pose joints, e.g.
``out = body.rest(beta_s); measure(out.vertices[0].numpy(), body.faces, out.joints[0].numpy())``.

Girths are tape-measure girths: the perimeter of the convex hull of one cross-section loop of the
mesh (a tape spans concavities such as the navel or the gap between the breasts). The loop is the
one enclosing the body's axis at that height, so the arms, which hang in separate loops below the
armpits, are excluded. Landmark heights come from the joints and the mesh (no fixed fractions of
the height), so they follow any shape. Definitions (``z`` = height):

- height: top of the head to the floor, the mesh's Z extent (max z - min z).
- crotch height: the lowest horizontal plane whose cross-section encloses the pelvis axis (found by
  bisection between the floor and the pelvis joint).
- inseam: crotch height above the floor (the floor is min z).
- armpit height: the highest plane (between spine2 and the shoulders) below which the upper arms
  are still loops of their own, beside the torso (bisection).
- chest: the largest girth between the spine2 joint and 1 cm below the armpit (bust/chest girth,
  horizontal).
- waist: the smallest girth between the spine1 joint and midway from spine2 to spine3 (natural
  waist, horizontal).
- hips: the largest girth between 1 cm above the crotch and the spine1 joint (buttocks,
  horizontal).
- neck: the smallest girth in planes normal to the neck axis (neck joint -> head joint), from the
  neck joint to 3/4 of the way to the head joint (the narrowest neck circumference).
- neck base: the girth in the plane through the neck joint normal to the neck axis (where a
  neckline sits; 1.13-1.40x the narrowest neck girth on Anny's extreme bodies, most on women).
- arm root: the largest girth normal to the upper arm (shoulder -> elbow joint) between 10% and
  60% of the way down it whose section is the arm alone, mean of both arms (where a sleeve sits).
- shoulder width: the left-right (X) extent of the torso loop in the horizontal plane through the
  arm-root (shoulder) joints: a bideltoid-like breadth of the A-pose shoulders.
- arm length: shoulder -> elbow -> wrist joint path length, mean of both arms.
- waist height: the height above the floor of the plane the waist girth is measured in.
- crotch length (total rise): front waist -> between the legs -> back waist, measured as a tape
  would, in the mid-sagittal plane (through the pelvis joint, normal +X): the convex hull of that
  section below the waist height, less its top chord. Trousers need it: their front and back
  crotch seams together must pass under the body.
"""
from __future__ import annotations

import numpy as np

from model.body import slicing
from model.body.spaces import POSE_JOINTS

_J = {name: i for i, name in enumerate(POSE_JOINTS)}
_UP = np.array([0.0, 0.0, 1.0])
BAND_SAMPLES = 12  # planes per search band (girth maxima/minima are smooth at ~1 cm spacing)


def _axis_point(joints: np.ndarray, z: float) -> np.ndarray:
    """The body axis at height z: the pelvis joint's (x, y)."""
    return np.array([joints[_J["pelvis"], 0], joints[_J["pelvis"], 1], z])


def _horizontal_hull(vertices, faces, joints, z):
    return slicing.enclosing_loop(vertices, faces, _axis_point(joints, z), _UP)


def _bisect(predicate, lo: float, hi: float, iterations: int = 11) -> float:
    """The boundary between predicate(lo) = False and predicate(hi) = True (monotone)."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if predicate(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def crotch_height(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> float:
    """z of the crotch: the lowest plane whose section encloses the pelvis axis."""
    floor = float(vertices[:, 2].min())
    return _bisect(lambda z: _horizontal_hull(vertices, faces, joints, z) is not None,
                   floor + 0.01, float(joints[_J["pelvis"], 2]))


def armpit_height(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> float:
    """z of the armpits: the highest plane where both upper arms are loops beside the torso."""
    def arms_merged(z: float) -> bool:
        origin = _axis_point(joints, z)
        points, labels = slicing.section(vertices, faces, origin, _UP)
        torso = slicing.enclosing_loop(vertices, faces, origin, _UP)
        if torso is None:
            return True
        x_lo, x_hi = torso[:, 0].min() + origin[0], torso[:, 0].max() + origin[0]
        left = right = False
        for k in range(labels.max() + 1):
            xs = points[labels == k, 0]
            left |= bool(xs.min() > x_hi)
            right |= bool(xs.max() < x_lo)
        return not (left and right)

    return _bisect(arms_merged, float(joints[_J["spine2"], 2]),
                   float(joints[[_J["left_shoulder"], _J["right_shoulder"]], 2].mean()))


def _band_girths(vertices, faces, joints, z_lo: float, z_hi: float) -> np.ndarray:
    zs = np.linspace(z_lo, z_hi, BAND_SAMPLES)
    hulls = [_horizontal_hull(vertices, faces, joints, z) for z in zs]
    return np.array([np.nan if h is None else slicing.perimeter(h) for h in hulls])


def crotch_length(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, waist_z: float) -> float:
    """Total rise (m): the tape length from the front waist under the crotch to the back waist in
    the mid-sagittal plane (convex hull of the section below `waist_z`, less the top chord)."""
    pelvis = joints[_J["pelvis"]]
    origin = np.array([pelvis[0], pelvis[1], 0.5 * (pelvis[2] + waist_z)])
    normal = np.array([1.0, 0.0, 0.0])
    points, labels = slicing.section(vertices, faces, origin, normal)
    if len(points) == 0:
        return float("nan")
    flat = (points - origin) @ slicing.plane_basis(normal).T     # (y, z) about origin
    top = waist_z - origin[2]
    best = None
    for k in range(labels.max() + 1):
        loop = flat[labels == k]
        below = loop[loop[:, 1] <= top]
        if len(below) < 3 or not slicing.inside_convex(slicing.convex_hull_2d(loop), np.zeros(2)):
            continue
        hull = slicing.convex_hull_2d(below)
        sides = np.linalg.norm(np.roll(hull, -1, axis=0) - hull, axis=1)
        chord = np.argmax(np.minimum(hull[:, 1], np.roll(hull, -1, axis=0)[:, 1]))  # the topmost edge
        length = float(sides.sum() - sides[chord])
        best = length if best is None else max(best, length)
    return float("nan") if best is None else best


def neck_girth(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> float:
    """The smallest girth normal to the neck axis between the neck joint and 3/4 of the way to the
    head joint (the neck's narrowest circumference, below the jaw)."""
    neck, head = joints[_J["neck"]], joints[_J["head"]]
    girths = [slicing.girth(vertices, faces, neck + s * (head - neck), head - neck)
              for s in np.linspace(0.0, 0.75, BAND_SAMPLES)]
    return float(np.nanmin(girths))


def neck_base_girth(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> float:
    """Girth through the neck joint, normal to the neck axis (the base of the neck)."""
    neck, head = joints[_J["neck"]], joints[_J["head"]]
    return slicing.girth(vertices, faces, neck, head - neck)


def arm_root_girth(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, chest: float) -> float:
    """Mean over both arms of the largest girth normal to the upper arm (shoulder -> elbow) whose
    section is the arm alone, between 10% and 60% of the way to the elbow. Sections nearer the
    shoulder also cut the torso (a loop over half the chest girth), and are skipped."""
    girths = []
    for side in ("left", "right"):
        s, e = joints[_J[f"{side}_shoulder"]], joints[_J[f"{side}_elbow"]]
        g = np.array([slicing.girth(vertices, faces, s + t * (e - s), e - s)
                      for t in np.linspace(0.1, 0.6, 26)])  # 2 % steps: the root is the first arm-only one
        arm = g[np.isfinite(g) & (g < 0.5 * chest)]
        girths.append(float(arm.max()) if len(arm) else float("nan"))
    return float(np.nanmean(girths)) if np.isfinite(girths).any() else float("nan")


def shoulder_width(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> float:
    """X extent of the torso loop through the shoulder joints' mean height."""
    z = float(joints[[_J["left_shoulder"], _J["right_shoulder"]], 2].mean())
    hull = _horizontal_hull(vertices, faces, joints, z)
    return float("nan") if hull is None else float(np.ptp(hull[:, 0]))


def arm_length(joints: np.ndarray) -> float:
    """Mean over both arms of |shoulder - elbow| + |elbow - wrist|."""
    lengths = []
    for side in ("left", "right"):
        s, e, w = (joints[_J[f"{side}_{n}"]] for n in ("shoulder", "elbow", "wrist"))
        lengths.append(np.linalg.norm(e - s) + np.linalg.norm(w - e))
    return float(np.mean(lengths))


def measure(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> dict[str, float]:
    """All measurements (m) of one canonical body; see the module docstring for definitions.

    Args:
        vertices: (V, 3) rest-pose vertices (m); faces: (F, 3) triangles (closed mesh);
        joints: (J, 3) the body's pose joints (POSE_JOINTS order).
    Returns:
        {height, chest, waist, hips, neck, neck_base, arm_root, shoulder_width, arm_length,
         inseam, crotch_height, armpit_height, waist_height, crotch_length}; NaN where a section
        is missing (e.g. a posed body).
    """
    v = np.asarray(vertices, dtype=np.float64)
    j = np.asarray(joints, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or j.shape != (len(POSE_JOINTS), 3):
        raise ValueError(f"measure needs vertices (V, 3) and joints ({len(POSE_JOINTS)}, 3) of one"
                         f" body, got {v.shape} and {j.shape}; index the batch, e.g. out.joints[0]")
    f = np.asarray(faces, dtype=np.int64)
    floor = float(v[:, 2].min())
    crotch = crotch_height(v, f, j)
    armpit = armpit_height(v, f, j)
    z = {name: float(j[_J[name], 2]) for name in ("spine1", "spine2", "spine3")}
    chest = float(np.nanmax(_band_girths(v, f, j, z["spine2"], armpit - 0.01)))
    waist_zs = np.linspace(z["spine1"], 0.5 * (z["spine2"] + z["spine3"]), BAND_SAMPLES)
    waist_girths = _band_girths(v, f, j, waist_zs[0], waist_zs[-1])
    waist_z = float(waist_zs[np.nanargmin(waist_girths)]) if np.isfinite(waist_girths).any() else float("nan")
    return {
        "height": float(v[:, 2].max() - floor),
        "chest": chest,
        "waist": float(np.nanmin(waist_girths)),
        "hips": float(np.nanmax(_band_girths(v, f, j, crotch + 0.01, z["spine1"]))),
        "neck": neck_girth(v, f, j),
        "neck_base": neck_base_girth(v, f, j),
        "arm_root": arm_root_girth(v, f, j, chest),
        "shoulder_width": shoulder_width(v, f, j),
        "arm_length": arm_length(j),
        "inseam": crotch - floor,
        "crotch_height": crotch - floor,
        "armpit_height": armpit - floor,
        "waist_height": waist_z - floor,
        "crotch_length": crotch_length(v, f, j, waist_z) if np.isfinite(waist_z) else float("nan"),
    }
