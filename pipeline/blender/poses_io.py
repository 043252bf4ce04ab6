"""Poses for the add-on's commands: a named pose or a retargeted BVH clip as pose.json data."""
from __future__ import annotations

from pathlib import Path


class PoseError(ValueError):
    """A pose name or motion file that cannot be used (names it and the fix)."""


def pose_frames(name: str | None, bvh: Path | None, fps: float | None, ground: bool) -> dict:
    """{joint_names, fps, source, ground_z, frames: [{theta (J, 3) rad, transl (3,) m}]}: theta
    relative to each joint's parent in world-aligned axes of the rest pose (model.body.lbs), our
    frame; with `ground`, every frame's lowest sole point is at height ground_z (m, the plane the
    rest body stands on: about -0.82 for the mean body, whose origin is at the pelvis), else None."""
    import numpy as np

    from model.body import spaces

    if name is not None:
        from model.body.poses import named_pose

        try:
            theta, transl, rate, ground_z = named_pose(name)[None], np.zeros((1, 3)), fps or 24.0, None
        except ValueError as exc:
            raise PoseError(str(exc)) from None
        source = name
    else:
        from model.body.retarget import load_bvh

        try:
            motion = load_bvh(bvh, fps=fps, ground=ground)
        except (OSError, ValueError) as exc:
            raise PoseError(f"{bvh}: {exc}" if str(bvh) not in str(exc) else str(exc)) from None
        theta, transl, rate, source = motion.theta, motion.transl, motion.fps, str(bvh)
        ground_z = float(motion.ground_z) if ground and motion.ground_z is not None else None
    frames = [{"theta": np.round(t, 9).tolist(), "transl": np.round(x, 9).tolist()} for t, x in zip(theta, transl)]
    return {"joint_names": list(spaces.POSE_JOINTS), "fps": float(rate), "source": source, "frames": frames,
            "ground_z": ground_z}
