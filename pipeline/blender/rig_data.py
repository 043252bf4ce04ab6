"""What a rigged export holds, as plain arrays (numpy only; no bpy): a skeleton, skinned meshes and a
pose sequence, in our frame (metres, Z up, -Y forward), with our own LBS as the reference.

    rig = Rig.from_canon(read_canon(art), faces, weights, alignment, name)  # a dressed sample
    rig = Rig.from_body(vertices, faces, weights, joints)                  # a bare body at rest
    rig.with_motion(theta, transl, names, fps)                             # the same rig, another motion
    rig.save(path); Rig.load(path)                                         # rig.npz
    rig.posed()                                                            # our LBS: per mesh (P, N, 3)

Poses follow `model.body.lbs`: one rotation per joint relative to its parent in world-aligned axes
of the rest pose, so the rest pose is all zeros and a pose does not depend on bone orientations.
The Blender side (`scene.py`) turns them into bone-local rotations of an armature whose bones point
from each joint to its child.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

_WEIGHT_SUM_TOL = 1e-3


class RigError(ValueError):
    """A rig whose arrays disagree (names the array and the fix)."""


@dataclasses.dataclass
class SkinnedMesh:
    """One mesh of a rig: rest vertices (N, 3) m, triangles (F, 3), skin weights (N, J) over the
    rig's joints (rows summing to 1)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray


@dataclasses.dataclass
class Rig:
    """A skeleton of J joints, its meshes and P poses (all float64, metres, radians).

    joint_names (J,), parents (J,) with -1 for the root at index 0, rest_joints (J, 3);
    theta (P, J, 3) axis-angles per pose, transl (P, 3) the root's translation per pose,
    pose_names (P,); fps: the action's frame rate (pose k sits at frame k + 1, the rest pose at 0).
    """

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    rest_joints: np.ndarray
    meshes: list[SkinnedMesh]
    theta: np.ndarray
    transl: np.ndarray
    pose_names: tuple[str, ...]
    fps: float = 24.0

    def __post_init__(self) -> None:
        self.rest_joints = np.asarray(self.rest_joints, np.float64)
        self.theta = np.asarray(self.theta, np.float64).reshape(-1, len(self.joint_names), 3)
        self.transl = np.asarray(self.transl, np.float64).reshape(len(self.theta), 3)
        self.validate()

    @property
    def n_poses(self) -> int:
        return len(self.theta)

    def validate(self) -> None:
        """Raise RigError naming the first inconsistent array."""
        j = len(self.joint_names)
        if len(self.parents) != j or self.rest_joints.shape != (j, 3):
            raise RigError(f"rig {self.name}: {j} joint names but parents {len(self.parents)}, "
                           f"rest_joints {self.rest_joints.shape}")
        if self.parents[0] != -1 or any(not 0 <= p < i for i, p in enumerate(self.parents) if i):
            raise RigError(f"rig {self.name}: parents must put the root first and every parent before its child")
        if len(self.pose_names) != self.n_poses:
            raise RigError(f"rig {self.name}: {len(self.pose_names)} pose names for {self.n_poses} poses")
        for m in self.meshes:
            n = len(m.vertices)
            if m.weights.shape != (n, j):
                raise RigError(f"rig {self.name}, mesh {m.name}: weights {m.weights.shape}, expected ({n}, {j})")
            if len(m.faces) and (m.faces.min() < 0 or m.faces.max() >= n):
                raise RigError(f"rig {self.name}, mesh {m.name}: face indices outside 0..{n - 1}")
            bad = np.abs(m.weights.sum(1) - 1.0) > _WEIGHT_SUM_TOL
            if bad.any() or not np.isfinite(m.vertices).all():
                raise RigError(f"rig {self.name}, mesh {m.name}: {int(bad.sum())} vertices whose weights do not sum "
                               "to 1, or non-finite vertices")

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_canon(cls, canon: dict, body_faces: np.ndarray, body_weights: np.ndarray, alignment: dict, name: str,
                   garment_name: str = "garment", fps: float = 24.0) -> Rig:
        """A dressed sample from its `canon` arrays (pipeline.canon.artifact.read_canon), its body's
        triangles (F, 3), weights (V, J) and alignment to the mean body ({"r": (3, 3), "t": (3,)},
        body.json): body + garment and the sample's poses, moved from canon's aligned frame back to
        the body's own (v = r v' + t, theta_j = r theta'_j), where `bodies` and artists have it."""
        from model.body import spaces

        r, t = np.asarray(alignment["r"], np.float64), np.asarray(alignment["t"], np.float64)
        def own(points):
            return np.asarray(points, np.float64) @ r.T + t

        body = SkinnedMesh("body", own(canon["body"]), np.asarray(body_faces, np.int64), _renormalised(body_weights))
        garment = SkinnedMesh(garment_name, own(canon["garment"]), canon["faces"].astype(np.int64),
                              _renormalised(canon["weights"]))
        p = len(canon["poses"])
        return cls(name=name, joint_names=tuple(spaces.POSE_JOINTS), parents=tuple(spaces.JOINT_PARENTS),
                   rest_joints=own(canon["rest_joints"]), meshes=[body, garment],
                   theta=np.asarray(canon["theta"], np.float64) @ r.T, transl=np.zeros((p, 3)),
                   pose_names=tuple(str(s) for s in canon["poses"]), fps=fps)

    @classmethod
    def from_body(cls, vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray, joints: np.ndarray,
                  name: str = "body") -> Rig:
        """A bare body at rest (no poses): vertices (V, 3), faces (F, 3), weights (V, J), joints (J, 3)."""
        from model.body import spaces

        return cls(name=name, joint_names=tuple(spaces.POSE_JOINTS), parents=tuple(spaces.JOINT_PARENTS),
                   rest_joints=joints, meshes=[SkinnedMesh("body", np.asarray(vertices, np.float64),
                                                           np.asarray(faces, np.int64), _renormalised(weights))],
                   theta=np.zeros((0, len(spaces.POSE_JOINTS), 3)), transl=np.zeros((0, 3)), pose_names=())

    def with_motion(self, theta: np.ndarray, transl: np.ndarray | None = None, names=None,
                    fps: float | None = None) -> Rig:
        """The same skeleton and meshes with another pose sequence theta (P, J, 3), transl (P, 3)."""
        theta = np.asarray(theta, np.float64)
        return dataclasses.replace(self, theta=theta, transl=np.zeros((len(theta), 3)) if transl is None else transl,
                                   pose_names=tuple(names) if names is not None else
                                   tuple(f"frame{k:04d}" for k in range(len(theta))), fps=fps or self.fps)

    # --- geometry ----------------------------------------------------------------------------
    def bone_tails(self, min_length: float = 0.02) -> np.ndarray:
        """(J, 3) where each bone's tail sits: the mean of its children's joints (a bone points to
        its child, as artists expect); a leaf or a bone shorter than `min_length` continues its
        parent's direction for 60% of the parent's length (at least `min_length`). Tails only orient
        the bones: deformation depends on the heads and the poses alone."""
        j = len(self.joint_names)
        children = [[c for c in range(j) if self.parents[c] == i] for i in range(j)]
        tails = np.zeros((j, 3))
        for i in range(j):
            head = self.rest_joints[i]
            if children[i]:
                tails[i] = self.rest_joints[children[i]].mean(0)
            if not children[i] or np.linalg.norm(tails[i] - head) < min_length:
                p = self.parents[i]
                d = head - self.rest_joints[p] if p >= 0 else np.array([0.0, 0.0, 1.0])
                length = max(0.6 * np.linalg.norm(d), min_length)
                tails[i] = head + length * d / max(np.linalg.norm(d), 1e-9)
        return tails

    def skinning_transforms(self) -> np.ndarray:
        """(P, J, 4, 4) our LBS transforms (model.body.lbs.forward_kinematics) of each pose."""
        import torch

        from model.body import lbs

        theta = torch.as_tensor(self.theta, dtype=torch.float64)
        rest = torch.as_tensor(self.rest_joints, dtype=torch.float64).expand(self.n_poses, -1, -1)
        transl = torch.as_tensor(self.transl, dtype=torch.float64)
        _, transforms = lbs.forward_kinematics(lbs.axis_angle_to_matrix(theta), rest, self.parents, transl)
        return transforms.numpy()

    def posed(self) -> list[np.ndarray]:
        """Per mesh, (P, N, 3) its vertices at every pose by our LBS (float64)."""
        import torch

        from model.body import lbs

        t = torch.as_tensor(self.skinning_transforms())
        return [lbs.lbs(torch.as_tensor(m.vertices).expand(self.n_poses, -1, -1), torch.as_tensor(m.weights), t).numpy()
                for m in self.meshes]

    # --- files -------------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """One .npz (float32 geometry, as the stages store it): the stage's rig.npz, which
        `nabc blender animate` re-poses with another motion."""
        f32 = np.float32
        arrays = {"name": np.array(self.name), "joint_names": np.array(self.joint_names),
                  "parents": np.array(self.parents), "rest_joints": self.rest_joints.astype(f32),
                  "theta": self.theta.astype(f32), "transl": self.transl.astype(f32),
                  "pose_names": np.array(self.pose_names, dtype=str), "fps": np.array(self.fps),
                  "mesh_names": np.array([m.name for m in self.meshes])}
        for k, m in enumerate(self.meshes):
            arrays.update({f"vertices_{k}": m.vertices.astype(f32), f"faces_{k}": m.faces.astype(np.int32),
                           f"weights_{k}": m.weights.astype(f32)})
        np.savez(path, **arrays)

    @classmethod
    def load(cls, path: Path) -> Rig:
        try:
            with np.load(path) as z:
                meshes = [SkinnedMesh(str(n), z[f"vertices_{k}"].astype(np.float64), z[f"faces_{k}"].astype(np.int64),
                                      _renormalised(z[f"weights_{k}"])) for k, n in enumerate(z["mesh_names"])]
                return cls(name=str(z["name"]), joint_names=tuple(str(s) for s in z["joint_names"]),
                           parents=tuple(int(p) for p in z["parents"]), rest_joints=z["rest_joints"], meshes=meshes,
                           theta=z["theta"], transl=z["transl"], pose_names=tuple(str(s) for s in z["pose_names"]),
                           fps=float(z["fps"]))
        except (OSError, KeyError, ValueError) as exc:
            raise RigError(f"{path}: not a rig file: {exc}") from None


def _renormalised(weights: np.ndarray) -> np.ndarray:
    """float64 weights with rows summing to exactly 1 (float32 files sum to 1 within ~1e-7)."""
    w = np.clip(np.asarray(weights, np.float64), 0.0, None)
    return w / np.maximum(w.sum(1, keepdims=True), 1e-12)
