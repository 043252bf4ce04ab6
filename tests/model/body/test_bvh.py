"""BVH reading, retargeting from a T-pose rest onto our A-pose rest, writing and resampling."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from core import rotations as rot
from model.body import bvh, poses, retarget, spaces
from model.body.spaces import POSE_JOINTS, joint_index

ROT = ["Zrotation", "Xrotation", "Yrotation"]

# A tiny CMU-style skeleton resting in a T-pose: Y up, facing +Z, centimetres. LHipJoint and
# Neck1 are BVH joints that our name map does not use. (name, offset, children, end site)
_LEFT_LEG = ("LHipJoint", (0, 0, 0), [("LeftUpLeg", (9, -6, 0), [("LeftLeg", (0, -42, 0), [
    ("LeftFoot", (0, -40, 0), [], (0, -3, 12))], None)], None)], None)
_RIGHT_LEG = ("RightUpLeg", (-9, -6, 0), [("RightLeg", (0, -42, 0), [
    ("RightFoot", (0, -40, 0), [], (0, -3, 12))], None)], None)


def _arm(side, sign):
    return (f"{side}Shoulder", (3 * sign, 10, 0), [(f"{side}Arm", (14 * sign, 0, 0), [
        (f"{side}ForeArm", (27 * sign, 0, 0), [
            (f"{side}Hand", (25 * sign, 0, 0), [], (8 * sign, 0, 0))], None)], None)], None)


_SPINE = ("LowerBack", (0, 8, 0), [("Spine", (0, 12, 0), [("Spine1", (0, 12, 0), [
    ("Neck", (0, 14, 0), [("Neck1", (0, 5, 0), [("Head", (0, 6, 0), [], (0, 15, 0))], None)],
     None), _arm("Left", 1), _arm("Right", -1)], None)], None)], None)
SKELETON = ("Hips", (0, 0, 0), [_LEFT_LEG, _RIGHT_LEG, _SPINE], None)


def _write_fixture(path, frames: list[dict[str, tuple]], fps: float = 120.0, skeleton=SKELETON) -> None:
    """Write the skeleton with per-frame {joint: (z, x, y) degrees}, "root": (x, y, z) cm."""
    lines, order = ["HIERARCHY"], []

    def emit(node, depth):
        name, offset, children, end = node
        pad = "  " * depth
        order.append(name)
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {offset[0]} {offset[1]} {offset[2]}")
        channels = (["Xposition", "Yposition", "Zposition"] if depth == 0 else []) + ROT
        lines.append(f"{pad}  CHANNELS {len(channels)} {' '.join(channels)}")
        for child in children:
            emit(child, depth + 1)
        if end is not None:
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET {end[0]} {end[1]} {end[2]}", f"{pad}  }}"])
        lines.append(pad + "}")

    emit(skeleton, 0)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {1 / fps:.10f}"]
    for frame in frames:
        row = list(frame.get("root", (0, 90, 0)))
        for name in order:
            row += list(frame.get(name, (0, 0, 0)))
        lines.append(" ".join(f"{x:g}" for x in row))
    path.write_text("\n".join(lines) + "\n")


def _direction(joints, a, b):
    d = joints[joint_index(b)] - joints[joint_index(a)]
    return d / np.linalg.norm(d)


@pytest.fixture
def fixture_motion(tmp_path):
    path = tmp_path / "tiny.bvh"
    _write_fixture(path, [{}, {"LeftForeArm": (0, 0, 90)},
                          {"LHipJoint": (0, -30, 0), "root": (0, 90, 10)}])
    return retarget.load_bvh(path)


def test_parser_reads_the_fixture(tmp_path):
    path = tmp_path / "tiny.bvh"
    _write_fixture(path, [{}, {}])
    clip = bvh.read_bvh(path)
    assert clip.names[:4] == ["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg"]
    assert clip.motion.shape == (2, 6 + 3 * (len(clip.names) - 1))
    assert clip.fps == pytest.approx(120.0)
    assert clip.rest_positions()[clip.names.index("LeftHand")] == pytest.approx([69, 42, 0])


def test_t_pose_rest_maps_to_our_t_pose_and_rotations_follow_the_world(body64, fixture_motion):
    m = fixture_motion
    assert m.theta.shape == (3, len(POSE_JOINTS), 3) and m.fps == pytest.approx(120.0)
    out = body64(np.full((1, 6), 0.5), None, m.theta, transl=m.transl)
    j = out.joints.numpy()
    # Frame 0 is the clip's T-pose rest: our arms go horizontal, the legs vertical.
    assert _direction(j[0], "left_shoulder", "left_elbow") @ [1, 0, 0] > 0.9999
    assert _direction(j[0], "left_elbow", "left_wrist") @ [1, 0, 0] > 0.9999
    assert _direction(j[0], "right_elbow", "right_wrist") @ [-1, 0, 0] > 0.9999
    assert _direction(j[0], "left_hip", "left_knee") @ [0, 0, -1] > 0.9999
    # Frame 1: the forearm turned 90 deg about BVH +Y: it points backward (+Y in our axes).
    assert _direction(j[1], "left_elbow", "left_wrist") @ [0, 1, 0] > 0.9999
    assert _direction(j[1], "left_shoulder", "left_elbow") @ [1, 0, 0] > 0.9999
    # Frame 2: an unmapped joint (LHipJoint) flexes the hip 30 deg forward; the root moves
    # 10 cm forward, scaled by our leg over the clip's leg.
    thigh = _direction(j[2], "left_hip", "left_knee")
    assert thigh @ np.array([0, -np.sin(np.pi / 6), -np.cos(np.pi / 6)]) > 0.9999
    leg = retarget._leg_length(spaces.MEAN_REST_JOINTS) / 0.82
    assert m.transl[2] == pytest.approx([0, -0.10 * leg, 0], abs=1e-9)
    assert not m.transl[0].any()


def _t_pose_rest() -> np.ndarray:
    """Our mean joints posed in the named T-pose (numpy FK), as a BVH rest skeleton."""
    world = retarget.world_from_local(poses.named_pose("t_pose")[None])[0]
    rest = spaces.MEAN_REST_JOINTS
    out = np.zeros_like(rest)
    for j, p in enumerate(spaces.JOINT_PARENTS):
        out[j] = rest[j] if p < 0 else out[p] + world[p] @ (rest[j] - rest[p])
    return out


def test_bvh_from_a_known_pose_maps_back_to_it(tmp_path, rng):
    theta = np.concatenate([poses.random_pose(rng, 4), poses.named_pose("walk")[None]])
    transl = np.cumsum(rng.normal(0, 0.02, (5, 3)), axis=0)
    transl -= transl[0]
    for rest in (None, _t_pose_rest()):  # our own A-pose rest, and a T-pose rest
        path = bvh.write_bvh(tmp_path / "known.bvh",
                             retarget.pose_to_clip(theta, 30.0, bvh_rest=rest, transl=transl))
        m = retarget.load_bvh(path)
        assert np.abs(rot.rotvec_to_matrix(m.theta) - rot.rotvec_to_matrix(theta)).max() < 1e-6
        assert np.abs(m.transl - transl).max() < 1e-6


def test_resampling_slerps_between_frames(tmp_path, rng):
    theta = poses.random_pose(rng, 3, scale=0.5)
    path = bvh.write_bvh(tmp_path / "a.bvh", retarget.pose_to_clip(theta, 30.0))
    m = retarget.load_bvh(path, fps=60)
    assert m.fps == 60 and len(m.theta) == 5
    r = rot.rotvec_to_matrix(m.theta)
    assert np.abs(r[::2] - rot.rotvec_to_matrix(theta)).max() < 1e-6
    # The in-between frame lies halfway along the geodesic, per joint.
    half = np.linalg.norm(rot.matrix_to_rotvec(np.swapaxes(r[0], -1, -2) @ r[1]), axis=-1)
    full = np.linalg.norm(rot.matrix_to_rotvec(np.swapaxes(r[0], -1, -2) @ r[2]), axis=-1)
    assert np.allclose(half, full / 2, atol=1e-6)


def test_name_map_from_toml(tmp_path, rng):
    names = {ours: f"mixamorig:{theirs}" for ours, theirs in retarget.MIXAMO_NAME_MAP.items()}
    theta = poses.random_pose(rng, 2)
    path = bvh.write_bvh(tmp_path / "m.bvh", retarget.pose_to_clip(theta, 24.0, name_map=names))
    toml = tmp_path / "map.toml"
    toml.write_text("[joints]\n" + "".join(f'{k} = "{v}"\n' for k, v in names.items()))
    m = retarget.load_bvh(path, name_map=toml)
    assert np.abs(rot.rotvec_to_matrix(m.theta) - rot.rotvec_to_matrix(theta)).max() < 1e-6


def test_bad_bvh_and_maps_raise(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n")
    with pytest.raises(ValueError, match="BVH"):
        bvh.read_bvh(path)
    _write_fixture(path, [{}])
    with pytest.raises(ValueError, match="unknown joint"):
        retarget.load_bvh(path, name_map={"tail": "Hips"})
    with pytest.raises(ValueError, match="pelvis"):
        retarget.load_bvh(path, name_map={"neck": "Neck"})
    with pytest.raises(ValueError, match="fps"):
        retarget.load_bvh(path, fps=0)


def _edited(node, rename=None, offsets=None, drop=()):
    """The skeleton with joints renamed {old: new}, given new offsets {name: (x, y, z)}, and the
    joints in ``drop`` removed, their children moved up with the offsets summed (a missing bone)."""
    rename, offsets = rename or {}, offsets or {}
    name, offset, children, end = node
    kids = []
    for child in children:
        moved = [(g[0], tuple(np.add(child[1], g[1])), g[2], g[3]) for g in child[2]]
        kids += [_edited(c, rename, offsets, drop) for c in (moved if child[0] in drop else [child])]
    return rename.get(name, name), offsets.get(name, offset), kids, end


def _load_quietly(path, **kwargs):
    """load_bvh, failing on any warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return retarget.load_bvh(path, **kwargs)


def _mean_joints(theta):
    """Posed joints (N, J, 3) of the mean body at poses theta (numpy FK)."""
    return retarget.posed_joints(theta, spaces.MEAN_REST_JOINTS)[0]


@pytest.mark.parametrize("bone", ["Neck", "LeftForeArm"])
def test_zero_length_bones_give_finite_poses(tmp_path, bone):
    # "Neck" on "Spine1" is the CMU conversion's; a zero LeftForeArm offset is a zero-length
    # upper arm, whose direction comes from the next bone with length (the forearm).
    path = tmp_path / "zero.bvh"
    _write_fixture(path, [{}, {"Neck": (0, 20, 0), "Spine1": (0, 10, 0)}, {"LeftArm": (-90, 0, 0)}],
                   skeleton=_edited(SKELETON, offsets={bone: (0, 0, 0)}))
    with np.errstate(all="raise"):  # no numpy warning on the way either
        m = _load_quietly(path)
    assert np.isfinite(m.theta).all() and np.isfinite(m.transl).all()
    rest = np.degrees(np.linalg.norm(m.theta[0], axis=-1))
    torso = [joint_index(n) for n in ("spine2", "spine3", "neck", "head", "left_clavicle", "right_clavicle")]
    assert rest[torso].max() < 1e-6 and rest[joint_index("spine1")] < 4  # the clip's lean only
    j = _mean_joints(m.theta)
    for a, b in (("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist")):
        assert _direction(j[0], a, b) @ [1, 0, 0] > 0.9999  # the clip's T-pose rest
        assert _direction(j[2], a, b) @ [0, 0, -1] > 0.9999  # the arm lowered 90 deg
    head = _direction(j[1], "neck", "head") @ _direction(j[0], "neck", "head")
    assert np.degrees(np.arccos(head)) == pytest.approx(30, abs=0.01)  # Spine1 and Neck together


def test_a_missing_bone_is_skipped_and_warned_about(tmp_path):
    path = tmp_path / "no_forearm.bvh"
    _write_fixture(path, [{}], skeleton=_edited(SKELETON, drop={"LeftForeArm"}))
    with pytest.warns(retarget.UnmappedJointWarning, match=r"left_elbow \('LeftForeArm' not in the file\)"):
        m = retarget.load_bvh(path)
    assert np.isfinite(m.theta).all()
    j = _mean_joints(m.theta)
    assert _direction(j[0], "left_shoulder", "left_wrist") @ [1, 0, 0] > 0.9999


def test_unmapped_arm_joints_are_warned_about(tmp_path):
    path = tmp_path / "renamed.bvh"
    _write_fixture(path, [{}, {"LeftUpperArm": (-80, 0, 0)}], skeleton=_edited(
        SKELETON, rename={"LeftArm": "LeftUpperArm", "LeftForeArm": "LeftLowerArm", "LeftHand": "LeftWrist"}))
    with pytest.warns(retarget.UnmappedJointWarning) as record:
        m = retarget.load_bvh(path)
    message = str(record[0].message)
    assert str(path) in message
    for name in ("LeftUpperArm", "LeftLowerArm", "LeftWrist", "dropped",
                 "left_shoulder ('LeftArm' not in the file)", "left_elbow", "left_wrist"):
        assert name in message
    assert "Right" not in message and np.isfinite(m.theta).all()
    # The default map on the intact fixture: LHipJoint and Neck1 act through the joints below
    # them, nothing is lost, nothing is said.
    _write_fixture(path, [{}])
    _load_quietly(path)


N_CHANNELS = 6 + 3 * 21  # the fixture: the root's 6, 3 for each of the other 21 joints


def _set(offset, text):
    """An edit setting the line ``offset`` lines after MOTION to text(old line)."""
    return lambda lines, m: lines.__setitem__(m + offset, text(lines[m + offset]))


# (edit, the line it breaks as an offset from the MOTION line or None, the message after it)
_BROKEN_MOTION = [
    (_set(4, lambda row: row.rsplit(" ", 1)[0]), 4,
     f"motion frame 2 has {N_CHANNELS - 1} values, expected {N_CHANNELS}"),
    (_set(3, lambda row: row + " 0"), 3, f"motion frame 1 has {N_CHANNELS + 1} values, expected {N_CHANNELS}"),
    (_set(1, lambda _: "Frames: 3"), None, "'Frames: 3' but the MOTION section has 2 rows"),
    (_set(4, lambda row: row.replace("90", "9O", 1)), 4, "motion frame 2 has a value that is not a finite number"),
    (_set(3, lambda row: row.replace("90", "nan", 1)), 3, "motion frame 1 has a value that is not a finite number"),
    (_set(1, lambda _: "Frames: 0"), 1, "the clip has no frames"),
    (_set(2, lambda _: "Frame Time: 0"), 2, "'Frame Time:' must be a positive number"),
    (_set(1, lambda _: "Frames 2"), 1, "expected 'Frames: <value>'"),
    (lambda lines, m: lines.__setitem__(slice(m, None), []), None, "no MOTION section"),
]


@pytest.mark.parametrize("edit, offset, message", _BROKEN_MOTION)
def test_motion_rows_are_validated(tmp_path, edit, offset, message):
    path = tmp_path / "rows.bvh"
    _write_fixture(path, [{}, {}])
    lines = path.read_text().splitlines()
    m = lines.index("MOTION")
    edit(lines, m)
    path.write_text("\n".join(lines) + "\n")
    where = f"BVH file {path}" + ("" if offset is None else f", line {m + offset + 1}")
    with pytest.raises(ValueError, match=re.escape(f"{where}: {message}")):
        bvh.read_bvh(path)


def test_hierarchy_errors_say_where(tmp_path):
    path = tmp_path / "h.bvh"
    _write_fixture(path, [{}])
    text = path.read_text()
    line = text.splitlines().index("  JOINT LHipJoint") + 1
    with pytest.raises(ValueError, match=rf"line {line + 2}: expected a finite number, got 'x'"):
        bvh.parse_bvh(text.replace("OFFSET 0 0 0\n    CHANNELS 3", "OFFSET 0 x 0\n    CHANNELS 3", 1),
                      source=str(path))
    with pytest.raises(ValueError, match="unknown channel"):
        bvh.parse_bvh(text.replace("Zrotation", "Zrot", 1))
    with pytest.raises(ValueError, match="'LeftLeg' is used twice"):
        bvh.parse_bvh(text.replace("JOINT RightLeg", "JOINT LeftLeg"))


def test_posed_joints_match_the_body_model(body64, rng):
    theta = poses.random_pose(rng, 3)
    transl = rng.normal(0, 0.1, (3, 3))
    out = body64(np.full((1, 6), 0.5), None, theta, transl=transl)
    pos, _ = retarget.posed_joints(theta, out.rest_joints[0].numpy(), transl)
    assert np.abs(pos - out.joints.numpy()).max() < 1e-9
