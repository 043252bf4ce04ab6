"""Room for the cloth between the arms and the body (`pipeline.sim.arm_clearance`), on the small
real Anny body along the tests' CMU-style walk, whose hanging arms brush the hips."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim.arm_clearance import ArmClearance, arm_gaps, clear_arms, raise_arms


@pytest.fixture(scope="module")
def walk_thetas(tmp_path_factory):
    """A 1.1 s gait cycle (CMU-style BVH at 120 fps) retargeted at 60 fps."""
    from model.body.retarget import load_bvh
    from tests.bvh_files import walk, write_cmu

    path = write_cmu(tmp_path_factory.mktemp("clip") / "walk.bvh", *walk(132))
    return load_bvh(path, fps=60.0).theta


def test_the_arms_are_raised_just_enough_and_smoothly(small_body, walk_thetas):
    from model.body.spaces import POSE_JOINTS

    cfg = ArmClearance(distance=0.05)
    before = arm_gaps(small_body, walk_thetas)
    assert before.min() < 0.02  # the walk's hands pass close to the hips: there is work to do
    out, report = clear_arms(small_body, walk_thetas, cfg)
    after = arm_gaps(small_body, out)
    assert after.min() >= cfg.distance - 1e-3 and report["frames_not_cleared"] == 0, report
    # only the shoulders turn, each by at most max_degrees, outward (both arms' gaps grew)
    changed = np.nonzero(np.abs(out - walk_thetas).max((0, 2)) > 1e-9)[0]
    assert {POSE_JOINTS[j] for j in changed} == {"left_shoulder", "right_shoulder"}
    assert (after.min(0) > before.min(0)).all() and 0 < max(report["max_degrees"]) <= cfg.max_degrees
    # just enough: a raise a quarter smaller leaves some frame closer than the distance
    degrees = np.array(report["max_degrees"])
    assert arm_gaps(small_body, raise_arms(walk_thetas, np.tile(0.75 * degrees, (len(walk_thetas), 1)),
                                           np.array(report["signs"]))).min() < cfg.distance
    # smooth: the angle changes by under a degree per frame (60 fps) where the raw need jumps
    angle = np.array(report["degrees"])
    assert angle.shape == (len(walk_thetas), 2) and np.abs(np.diff(angle, axis=0)).max() < 1.0


def test_a_clear_clip_or_distance_zero_is_played_as_it_is(small_body, walk_thetas):
    out, report = clear_arms(small_body, walk_thetas, ArmClearance(distance=0.0))
    assert np.array_equal(out, walk_thetas) and report["raised_frames"] == [0, 0]
    raised = raise_arms(walk_thetas, np.full((len(walk_thetas), 2), 20.0), np.array(
        clear_arms(small_body, walk_thetas, ArmClearance(distance=0.05))[1]["signs"]))
    out, report = clear_arms(small_body, raised, ArmClearance(distance=0.02))
    assert np.array_equal(out, raised) and report["raised_frames"] == [0, 0]
    with pytest.raises(ValueError, match="ArmClearance"):
        ArmClearance(distance=-0.01)
