"""BVH motion capture: a reader and writer of the HIERARCHY/MOTION text format (our own parser,
vectorised over frames); ``model.body.retarget.load_bvh`` retargets a clip onto our pose joints.

Format conventions followed: each joint's rotation channels compose in the listed order,
R = R_c1 R_c2 R_c3 (angles in degrees), local translation = OFFSET, plus the position channels
for the root (the root's OFFSET is usually zero). A non-root joint with position channels takes
them as its local translation instead of the OFFSET.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core import rotations as rot


@dataclass
class BvhClip:
    """A parsed BVH file (Jb joints, N frames, C channels; BVH units and axes)."""

    names: list[str]
    parents: list[int]                 # -1 for the root; parents come before children
    offsets: np.ndarray                # (Jb, 3)
    channels: list[list[str]]          # per joint, e.g. ["Zrotation", "Xrotation", "Yrotation"]
    end_sites: dict[int, np.ndarray]   # joint index -> End Site offset (3,)
    motion: np.ndarray                 # (N, C) channel values, joints in order
    frame_time: float                  # seconds

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def _channel_slices(self) -> list[tuple[int, int]]:
        starts = np.cumsum([0] + [len(c) for c in self.channels])
        return [(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]

    def local_rotations(self) -> np.ndarray:
        """(N, Jb, 3, 3) each joint's rotation relative to its parent."""
        out = np.tile(np.eye(3), (len(self.motion), len(self.names), 1, 1))
        for j, (a, b) in enumerate(self._channel_slices()):
            axes = [c[0].upper() for c in self.channels[j] if c.lower().endswith("rotation")]
            cols = [a + k for k, c in enumerate(self.channels[j]) if c.lower().endswith("rotation")]
            if len(axes) == 3:
                out[:, j] = rot.euler_to_matrix(np.radians(self.motion[:, cols]), "".join(axes))
            else:  # fewer rotation channels: compose what there is
                for axis, col in zip(axes, cols):
                    out[:, j] = out[:, j] @ rot.axis_rotation(axis, np.radians(self.motion[:, col]))
        return out

    def local_translations(self) -> np.ndarray:
        """(N, Jb, 3) each joint's translation in its parent's frame."""
        out = np.broadcast_to(self.offsets, (len(self.motion),) + self.offsets.shape).copy()
        for j, (a, b) in enumerate(self._channel_slices()):
            pos = {c[0].upper(): a + k for k, c in enumerate(self.channels[j])
                   if c.lower().endswith("position")}
            for axis, col in pos.items():
                base = out[:, j, "XYZ".index(axis)] if self.parents[j] < 0 else 0.0
                out[:, j, "XYZ".index(axis)] = base + self.motion[:, col]
        return out

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, Jb, 3, 3) world rotations and (N, Jb, 3) world positions of every joint."""
        local_r, local_t = self.local_rotations(), self.local_translations()
        g_rot, g_pos = np.empty_like(local_r), np.empty_like(local_t)
        for j, p in enumerate(self.parents):
            if p < 0:
                g_rot[:, j], g_pos[:, j] = local_r[:, j], local_t[:, j]
            else:
                g_rot[:, j] = g_rot[:, p] @ local_r[:, j]
                g_pos[:, j] = g_pos[:, p] + (g_rot[:, p] @ local_t[:, j, :, None])[..., 0]
        return g_rot, g_pos

    def rest_positions(self) -> np.ndarray:
        """(Jb, 3) world joint positions with every channel at zero (the clip's rest pose)."""
        pos = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] + (pos[p] if p >= 0 else 0.0)
        return pos


@dataclass
class _Cursor:
    tokens: list[str]
    i: int = 0
    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[list[float]] = field(default_factory=list)
    channels: list[list[str]] = field(default_factory=list)
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)

    def take(self, expected: str | None = None) -> str:
        if self.i >= len(self.tokens):
            raise ValueError(f"BVH ended early{'' if expected is None else f', expected {expected!r}'}")
        tok = self.tokens[self.i]
        self.i += 1
        if expected is not None and tok.upper() != expected.upper():
            raise ValueError(f"BVH parse error at token {self.i}: expected {expected!r}, got {tok!r}")
        return tok

    def floats(self, n: int) -> list[float]:
        try:
            return [float(self.take()) for _ in range(n)]
        except ValueError as exc:
            raise ValueError(f"BVH parse error near token {self.i}: {exc}") from exc


def _parse_joint(c: _Cursor, parent: int) -> None:
    index = len(c.names)
    c.names.append(c.take())
    c.parents.append(parent)
    c.take("{")
    c.take("OFFSET")
    c.offsets.append(c.floats(3))
    c.take("CHANNELS")
    c.channels.append([c.take() for _ in range(int(c.take()))])
    while True:
        tok = c.take()
        if tok.upper() == "JOINT":
            _parse_joint(c, index)
        elif tok.upper() == "END":
            c.take("Site")
            c.take("{")
            c.take("OFFSET")
            c.end_sites[index] = np.array(c.floats(3))
            c.take("}")
        elif tok == "}":
            return
        else:
            raise ValueError(f"BVH parse error: unexpected {tok!r} in joint {c.names[index]!r}")


def parse_bvh(text: str) -> BvhClip:
    """Parse BVH text; ValueError with the position on malformed input."""
    c = _Cursor(text.split())
    c.take("HIERARCHY")
    c.take("ROOT")
    _parse_joint(c, -1)
    c.take("MOTION")
    c.take("Frames:")
    n = int(c.take())
    c.take("Frame")
    c.take("Time:")
    frame_time = float(c.take())
    n_channels = sum(len(ch) for ch in c.channels)
    values = c.tokens[c.i:]
    if len(values) < n * n_channels or frame_time <= 0:
        raise ValueError(f"BVH motion has {len(values)} values for {n} frames x {n_channels} "
                         f"channels (frame time {frame_time})")
    motion = np.asarray(values[:n * n_channels], dtype=np.float64).reshape(n, n_channels)
    return BvhClip(c.names, c.parents, np.asarray(c.offsets, float), c.channels, c.end_sites,
                   motion, frame_time)


def read_bvh(path: str | Path) -> BvhClip:
    return parse_bvh(Path(path).read_text())


def format_bvh(clip: BvhClip) -> str:
    """BVH text of a clip (inverse of parse_bvh)."""
    children: dict[int, list[int]] = {j: [] for j in range(len(clip.names))}
    for j, p in enumerate(clip.parents):
        if p >= 0:
            children[p].append(j)
    lines, order = ["HIERARCHY"], []  # order: joints as written (depth first)

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        order.append(j)
        lines.append(f"{pad}{'ROOT' if clip.parents[j] < 0 else 'JOINT'} {clip.names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET " + " ".join(f"{x:.6f}" for x in clip.offsets[j]))
        lines.append(f"{pad}  CHANNELS {len(clip.channels[j])} " + " ".join(clip.channels[j]))
        for child in children[j]:
            emit(child, depth + 1)
        if j in clip.end_sites:
            end = " ".join(f"{x:.6f}" for x in clip.end_sites[j])
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {end}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    # Channel values must follow the depth-first order the hierarchy is written in.
    slices = clip._channel_slices()
    columns = np.concatenate([np.arange(*slices[j]) for j in order]).astype(int)
    lines += ["MOTION", f"Frames: {len(clip.motion)}", f"Frame Time: {clip.frame_time:.10f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in clip.motion[:, columns]]
    return "\n".join(lines) + "\n"


def write_bvh(path: str | Path, clip: BvhClip) -> Path:
    """Write a clip as a .bvh file (see retarget.pose_to_clip to make one from our poses)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(format_bvh(clip))
    return path
