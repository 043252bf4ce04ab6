"""Motion from real captures: clips shaped like the public CMU conversion (cgspeed: 31 joints, Y
up, its own units with the hips ~17 high, 120 fps, Zrotation Yrotation Xrotation channels, a
zero-length Neck on Spine1, clavicles starting at the spine and hip joints at the hips, legs
splayed 20 deg at rest) retarget to finite poses inside the range of motion and stand on the
ground; the range of motion holds ordinary human poses and refuses impossible ones.

No real capture is downloaded: ``write_cmu`` writes the skeleton with offsets of the sizes the
conversion has, and the tests drive it with a few frames of motion.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from core import rotations as rot
from model.body import bvh, limits, poses, retarget
from model.body.spaces import MEAN_REST_JOINTS, POSE_JOINTS, joint_index
from tests.bvh_files import CMU_NAMES, STANDING_HIPS, walk, write_cmu


def _load_quietly(path, **kwargs) -> retarget.Motion:
    """load_bvh, failing on any warning (ours or numpy's)."""
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        return retarget.load_bvh(path, **kwargs)


def _direction(joints, a, b):
    d = joints[..., joint_index(b), :] - joints[..., joint_index(a), :]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def test_the_writer_gives_the_cgspeed_layout(tmp_path):
    n, root = 3, np.tile([0, STANDING_HIPS, 0], (3, 1))
    clip = bvh.read_bvh(write_cmu(tmp_path / "01_01.bvh", {}, root))
    assert clip.names == CMU_NAMES and len(clip.names) == 31 and clip.fps == pytest.approx(120, rel=1e-4)
    assert clip.motion.shape == (n, 6 + 3 * 30)
    rest = clip.rest_positions()
    assert not clip.offsets[clip.names.index("Neck")].any()  # the zero-length bone
    assert np.linalg.norm(rest[clip.names.index("Neck")] - rest[clip.names.index("Spine1")]) == 0
    assert 15 < -rest[clip.names.index("LeftToeBase"), 1] < 17  # hips ~17 units above the floor


def test_a_rest_clip_keeps_our_torso_at_rest_and_gives_a_t_pose(tmp_path):
    root = np.tile([0, STANDING_HIPS, 0], (4, 1))
    m = _load_quietly(write_cmu(tmp_path / "rest.bvh", {}, root))  # the default map: no warning
    assert np.isfinite(m.theta).all() and m.fps == pytest.approx(120, rel=1e-4)  # 'Frame Time: 0.008333'
    angle = np.degrees(np.linalg.norm(m.theta, axis=-1))  # (T, J)
    torso = [joint_index(n) for n in ("spine2", "spine3", "neck", "head", "left_clavicle", "right_clavicle",
                                      "left_wrist", "right_wrist")]
    assert angle[:, torso].max() < 1e-6
    assert angle[:, joint_index("spine1")].max() < 4  # the clip's overall lean, 2.4 deg back
    j, _ = retarget.posed_joints(m.theta, MEAN_REST_JOINTS)
    for side, sign in (("left", 1), ("right", -1)):
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist")):
            assert (_direction(j, f"{side}_{a}", f"{side}_{b}") @ [sign, 0, 0] > 0.999).all()


def test_standing_and_walking_lie_within_the_range_of_motion(tmp_path):
    rotations, root = walk(24)
    m = _load_quietly(write_cmu(tmp_path / "walk.bvh", rotations, root))
    assert m.theta.shape == (24, len(POSE_JOINTS), 3) and np.isfinite(m.theta).all()
    inside = limits.within_limits(m.theta)
    assert inside.all(), [(POSE_JOINTS[j], t) for t, j in zip(*np.nonzero(~inside))]
    j, _ = retarget.posed_joints(m.theta, MEAN_REST_JOINTS, m.transl)
    upper_arm = _direction(j, "left_shoulder", "left_elbow")
    assert (upper_arm @ [0, 0, -1] > np.cos(np.radians(25))).all()  # hanging, swinging +-20 deg
    # The arm-at-side frames are outside the sampling prior: it keeps random arms off the torso.
    u = limits.to_limit_frame(m.theta)[:, joint_index("left_shoulder")]
    assert (u[:, 1] > limits.SAMPLE_HI[joint_index("left_shoulder"), 1]).any()
    # Root motion: 1.2 units per frame forward (BVH +Z), in metres by our leg over the clip's.
    step = np.diff(m.transl, axis=0)
    assert np.allclose(step[:, 1], step[0, 1]) and -0.1 < step[0, 1] < -0.05


def _lowest_vertex(body, motion):
    out = body(np.full((1, 6), 0.5), None, motion.theta, transl=motion.transl)
    return out.vertices.numpy()[..., 2].min(axis=1)  # (T,)


def test_ground_alignment_stands_the_mesh_on_the_ground(body64, tmp_path):
    rotations, root = walk(9)
    root[4, 1] += 6.0  # a jump in frame 4: ~0.3 m
    path = write_cmu(tmp_path / "walk.bvh", rotations, root)
    plain = _load_quietly(path)
    assert plain.ground_z is None and not plain.transl[0].any()
    frame, clip = _load_quietly(path, ground=True), _load_quietly(path, ground="clip")
    assert frame.ground_z == clip.ground_z == pytest.approx(-0.8194, abs=1e-3)  # the mean body's soles
    # "frame" (True): the lowest point of the skinned body lies on the ground in every frame.
    assert np.abs(_lowest_vertex(body64, frame) - frame.ground_z).max() < 0.01
    # "clip": one shift; the lowest frame touches, the jump stays ~0.3 m in the air.
    low = _lowest_vertex(body64, clip) - clip.ground_z
    assert np.abs(low.min()) < 0.01 and low[4] > 0.25
    assert np.allclose(clip.transl - plain.transl, clip.transl[0] - plain.transl[0])
    # Resampled first, then aligned: the 30 fps frames stand on the ground too.
    slow = _load_quietly(path, fps=30, ground=True)
    assert slow.fps == 30 and np.abs(_lowest_vertex(body64, slow) - slow.ground_z).max() < 0.01
    with pytest.raises(ValueError, match="ground"):
        retarget.load_bvh(path, ground="floor")


def test_sole_points_bound_the_feet_of_random_poses(body64, rng):
    theta = poses.random_pose(rng, 16)
    motion = retarget.Motion(theta=theta, transl=np.zeros((16, 3)), fps=30.0, source_fps=30.0)
    aligned = retarget.ground_align(motion)
    out = body64(np.full((1, 6), 0.5), None, theta, transl=aligned.transl)
    weights = body64.skin_weights.detach().numpy()
    on_feet = weights[:, [joint_index("left_ankle"), joint_index("right_ankle")]].sum(1) > 0.5
    lowest = out.vertices.numpy()[:, on_feet, 2].min(axis=1)  # the feet, whatever the hands do
    assert np.abs(lowest - aligned.ground_z).max() < 0.01


# --- the range of motion ---------------------------------------------------------------------

def _rotvec(*steps: tuple[str, float]) -> np.ndarray:
    """Axis-angle (rad) of rotations about world axes applied in order, e.g. ("X", -90)."""
    m = np.eye(3)
    for axis, deg in steps:
        m = rot.axis_rotation(axis, np.radians(deg)) @ m
    return rot.matrix_to_rotvec(m)


def _arm_to_side() -> np.ndarray:
    """The left shoulder rotation that takes the rest upper arm (48 deg below horizontal) down to
    the side: 41.7 deg of adduction."""
    humerus = MEAN_REST_JOINTS[joint_index("left_elbow")] - MEAN_REST_JOINTS[joint_index("left_shoulder")]
    return rot.rotation_between(humerus, np.array([0.0, 0.0, -1.0]))


def _shoulder(*steps) -> np.ndarray:
    """The arm first lowered to the side, then turned about world axes (see _rotvec)."""
    return rot.matrix_to_rotvec(rot.rotvec_to_matrix(_rotvec(*steps)) @ _arm_to_side())


def _elbow(flexion: float) -> np.ndarray:
    """Flexion (deg) about the left elbow hinge relative to the rest (43.2 deg flexed)."""
    return np.radians(flexion) * limits.LIMIT_FRAMES[joint_index("left_elbow"), 0]


def _pose(**left_and_central) -> np.ndarray:
    """theta (J, 3) from {joint: axis-angle rad}; each left joint mirrored onto the right one."""
    theta = np.zeros((len(POSE_JOINTS), 3))
    for name, value in left_and_central.items():
        theta[joint_index(name)] = value
        if name.startswith("left_"):
            theta[joint_index(name.replace("left_", "right_"))] = np.asarray(value) * [1, -1, -1]
    return theta


ORDINARY_POSES = {
    "arms at the sides": _pose(left_shoulder=_shoulder(), left_elbow=_elbow(-38)),
    "arms at the sides, palms forward": _pose(left_shoulder=_shoulder(("Z", 80)), left_elbow=_elbow(-40)),
    "arms at the sides, palms back": _pose(left_shoulder=_shoulder(("Z", -80)), left_elbow=_elbow(-40)),
    "arm swing forward": _pose(left_shoulder=_shoulder(("X", -40)), left_elbow=_elbow(-20)),
    "arm swing back": _pose(left_shoulder=_shoulder(("X", 45)), left_elbow=_elbow(-30)),
    "arms forward": _pose(left_shoulder=_shoulder(("X", -90)), left_elbow=_elbow(-43)),
    "arms overhead (flexion)": _pose(left_shoulder=_shoulder(("X", -170)), left_elbow=_elbow(-43)),
    "arms overhead (abduction)": _pose(left_shoulder=_rotvec(("Y", -135)), left_elbow=_elbow(-43)),
    "hands on the hips": _pose(left_shoulder=_shoulder(("Y", -30), ("Z", 20)), left_elbow=_elbow(50)),
    "arms crossed": _pose(left_shoulder=_shoulder(("X", -30), ("Z", -40)), left_elbow=_elbow(85)),
    "hand to the shoulder": _pose(left_shoulder=_shoulder(("X", -20)), left_elbow=_elbow(100)),
    "walking stance": _pose(left_hip=_rotvec(("X", 20)), left_knee=_rotvec(("X", -9)), left_ankle=_rotvec(("X", 15))),
    "running swing": _pose(left_hip=_rotvec(("X", -70)), left_knee=_rotvec(("X", 120)),
                           left_ankle=_rotvec(("X", 30))),
    "sitting": _pose(spine1=_rotvec(("X", 10)), left_hip=_rotvec(("X", -90)), left_knee=_rotvec(("X", 90))),
    "cross-legged": _pose(left_hip=_rotvec(("Z", 40), ("Y", -35), ("X", -85)), left_knee=_rotvec(("X", 130))),
    "deep squat": _pose(spine1=_rotvec(("X", 30)), spine2=_rotvec(("X", 15)),
                        left_hip=_rotvec(("X", -115), ("Y", -20), ("Z", 15)), left_knee=_rotvec(("X", 145)),
                        left_ankle=_rotvec(("X", -35))),
    "tiptoe": _pose(left_ankle=_rotvec(("X", 45))),
    "bend to the floor": _pose(spine1=_rotvec(("X", 35)), spine2=_rotvec(("X", 20)), spine3=_rotvec(("X", 12)),
                               left_hip=_rotvec(("X", -90))),
    "look over the shoulder": _pose(spine3=_rotvec(("Z", 15)), neck=_rotvec(("Z", 40)), head=_rotvec(("Z", 35))),
    "look up": _pose(neck=_rotvec(("X", -35)), head=_rotvec(("X", -25))),
    "shrug": _pose(left_clavicle=_rotvec(("Y", -30))),
}


@pytest.mark.parametrize("name", sorted(ORDINARY_POSES))
def test_ordinary_poses_are_within_the_range_of_motion(name):
    inside = limits.within_limits(ORDINARY_POSES[name])
    assert inside.all(), [POSE_JOINTS[j] for j in np.flatnonzero(~inside)]


def test_named_poses_are_within_the_range_of_motion():
    for name in poses.POSE_NAMES:
        assert limits.within_limits(poses.named_pose(name)).all(), name


@pytest.mark.parametrize("joint, theta", [
    ("left_knee", _pose(left_knee=_rotvec(("X", -90)))),  # bent backwards 90 deg
    ("left_elbow", _pose(left_elbow=_elbow(-43.2 - 90))),  # hyperextended 90 deg
    ("neck", _pose(neck=_rotvec(("Z", 100)), head=_rotvec(("Z", 80)))),  # the head turned 180
    ("left_hip", _pose(left_hip=_rotvec(("X", 90)))),  # the leg 90 deg behind the body
    ("left_ankle", _pose(left_ankle=_rotvec(("X", -80)))),  # toes up to the shin
])
def test_impossible_poses_are_out_of_range(joint, theta):
    inside = limits.within_limits(theta)
    assert not inside[joint_index(joint)]
    assert not inside[joint_index(joint.replace("left_", "right_"))]  # its mirror too


def test_the_sampling_prior_lies_inside_the_range_of_motion():
    assert (limits.SAMPLE_LO >= limits.LIMIT_LO).all() and (limits.SAMPLE_HI <= limits.LIMIT_HI).all()
    assert (limits.SAMPLE_LO < limits.SAMPLE_HI).all()
