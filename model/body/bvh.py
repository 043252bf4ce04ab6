"""BVH motion capture: a reader and writer of the HIERARCHY/MOTION text format (our own parser,
vectorised over frames); ``model.body.retarget.load_bvh`` retargets a clip onto our pose joints.

Format conventions followed: each joint's rotation channels compose in the listed order,
R = R_c1 R_c2 R_c3 (angles in degrees), local translation = OFFSET, plus the position channels
for the root (the root's OFFSET is usually zero). A non-root joint with position channels takes
them as its local translation instead of the OFFSET.
"""
from __future__ import annotations

import itertools
import re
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
    source: str | None = None          # the file it was read from, for messages

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def _channel_slices(self) -> list[tuple[int, int]]:
        starts = np.cumsum([0] + [len(c) for c in self.channels])
        return [(int(a), int(b)) for a, b in itertools.pairwise(starts)]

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


_CHANNEL_NAMES = {f"{axis}{kind}" for axis in "XYZ" for kind in ("position", "rotation")}


def _where(source: str | None, line: int | None = None) -> str:
    """The location prefix of a parse error: 'BVH file walk.bvh, line 12'."""
    out = "BVH text" if source is None else f"BVH file {source}"
    return out if line is None else f"{out}, line {line}"


@dataclass
class _Cursor:
    """Hierarchy tokens with their 1-based line numbers, for errors that say where."""

    tokens: list[str]
    lines: list[int]
    source: str | None
    i: int = 0
    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[list[float]] = field(default_factory=list)
    channels: list[list[str]] = field(default_factory=list)
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)

    def error(self, message: str, at: int) -> ValueError:
        """A ValueError located at the line of token ``at``."""
        line = self.lines[min(at, len(self.lines) - 1)] if self.lines else None
        return ValueError(f"{_where(self.source, line)}: {message}")

    def take(self, expected: str | None = None) -> str:
        if self.i >= len(self.tokens):
            raise ValueError(f"{_where(self.source)}: the HIERARCHY ended early"
                             f"{'' if expected is None else f', expected {expected!r}'}")
        tok = self.tokens[self.i]
        if expected is not None and tok.upper() != expected.upper():
            raise self.error(f"expected {expected!r}, got {tok!r}", self.i)
        self.i += 1
        return tok

    def number(self, kind=float) -> float:
        tok = self.take()
        try:
            value = kind(tok)
        except ValueError:
            value = None
        if value is None or not np.isfinite(value):
            raise self.error(f"expected a{' whole' if kind is int else ''} finite number, got {tok!r}", self.i - 1)
        return value


def _parse_joint(c: _Cursor, parent: int) -> None:
    index = len(c.names)
    name = c.take()
    if name in c.names:
        raise c.error(f"joint name {name!r} is used twice (joints are mapped by name)", c.i - 1)
    c.names.append(name)
    c.parents.append(parent)
    c.take("{")
    c.take("OFFSET")
    c.offsets.append([c.number() for _ in range(3)])
    c.take("CHANNELS")
    channels = [c.take() for _ in range(c.number(int))]
    unknown = [ch for ch in channels if ch.capitalize() not in _CHANNEL_NAMES]
    if unknown:
        raise c.error(f"joint {name!r} has unknown channel(s) {unknown}; channels are "
                      f"X/Y/Z + position/rotation", c.i - 1)
    c.channels.append(channels)
    while True:
        tok = c.take()
        if tok.upper() == "JOINT":
            _parse_joint(c, index)
        elif tok.upper() == "END":
            c.take("Site")
            c.take("{")
            c.take("OFFSET")
            c.end_sites[index] = np.array([c.number() for _ in range(3)])
            c.take("}")
        elif tok == "}":
            return
        else:
            raise c.error(f"unexpected {tok!r} in joint {name!r}", c.i - 1)


def _parse_hierarchy(lines: list[str], source: str | None) -> _Cursor:
    """The joints of the HIERARCHY section (lines before MOTION)."""
    pairs = [(tok, k + 1) for k, line in enumerate(lines) for tok in line.split()]
    c = _Cursor([t for t, _ in pairs], [k for _, k in pairs], source)
    c.take("HIERARCHY")
    c.take("ROOT")
    _parse_joint(c, -1)
    if c.i < len(c.tokens):
        raise c.error(f"unexpected {c.tokens[c.i]!r} after the root joint (one ROOT per file)", c.i)
    return c


def _header_value(lines: list[str], k: int, label: str, source: str | None) -> tuple[str, int]:
    """The value after ``label`` (e.g. 'Frame Time:') on the next non-blank line from index k,
    and the index of the line after it. Any run of spaces in the label matches any spaces."""
    while k < len(lines) and not lines[k].strip():
        k += 1
    pattern = r"\s*" + r"\s+".join(map(re.escape, label.split())) + r"\s*(\S+)\s*"
    match = re.fullmatch(pattern, lines[k], re.IGNORECASE) if k < len(lines) else None
    if match is None:
        found = repr(lines[k].strip()) if k < len(lines) else "the end of the file"
        raise ValueError(f"{_where(source, min(k, len(lines)) + 1)}: expected '{label} <value>' in "
                         f"the MOTION header, got {found}")
    return match.group(1), k + 1


def _motion_header(lines: list[str], k: int, source: str | None) -> tuple[int, float, int]:
    """(frame count, frame time s, index of the first motion row) from the lines after MOTION."""
    frames, k = _header_value(lines, k, "Frames:", source)
    if not frames.isdigit():
        raise ValueError(f"{_where(source, k)}: 'Frames:' must be a whole number, got {frames!r}")
    if int(frames) == 0:
        raise ValueError(f"{_where(source, k)}: the clip has no frames ('Frames: 0')")
    time, k = _header_value(lines, k, "Frame Time:", source)
    try:
        frame_time = float(time)
    except ValueError:
        frame_time = float("nan")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise ValueError(f"{_where(source, k)}: 'Frame Time:' must be a positive number of "
                         f"seconds, got {time!r}")
    return int(frames), frame_time, k


def _motion_rows(lines: list[str], first: int, n_frames: int, n_channels: int,
                 source: str | None) -> np.ndarray:
    """(N, C) channel values of the rows from line index ``first``; every row must hold
    exactly C numbers (a short or long row would shift every later channel)."""
    rows = [k for k in range(first, len(lines)) if lines[k].strip()]  # blank lines are no frames
    split = [lines[k].split() for k in rows]
    counts = np.fromiter(map(len, split), int, len(split))
    bad = np.flatnonzero(counts != n_channels)
    if bad.size:
        b = int(bad[0])
        raise ValueError(f"{_where(source, rows[b] + 1)}: motion frame {b + 1} has {counts[b]} values, "
                         f"expected {n_channels} (one per channel); {bad.size} such row(s) in all")
    if len(rows) != n_frames:
        raise ValueError(f"{_where(source)}: 'Frames: {n_frames}' but the MOTION section has "
                         f"{len(rows)} rows")
    try:
        motion = np.array([v for row in split for v in row], dtype=np.float64)
    except ValueError:
        motion = None
    finite = None if motion is None else np.isfinite(motion).reshape(n_frames, n_channels).all(1)
    if motion is None or not finite.all():
        b = _first_bad_row(split) if motion is None else int(np.flatnonzero(~finite)[0])
        raise ValueError(f"{_where(source, rows[b] + 1)}: motion frame {b + 1} has a value that is "
                         f"not a finite number: {lines[rows[b]].strip()[:80]!r}")
    return motion.reshape(n_frames, n_channels)


def _first_bad_row(split: list[list[str]]) -> int:
    """Index of the first row with a token float() rejects (only called on the error path)."""
    for b, row in enumerate(split):
        try:
            [float(v) for v in row]
        except ValueError:
            return b
    return 0


def parse_bvh(text: str, source: str | None = None) -> BvhClip:
    """Parse BVH text (``source``: the file name to put in errors).

    Raises ValueError naming the file and line on malformed input: a bad hierarchy, a missing or
    bad 'Frames:' / 'Frame Time:' header, zero frames, a motion row without exactly one value
    per channel, a row count other than 'Frames:', or a value that is not a finite number.
    """
    lines = text.splitlines()
    at = next((k for k, line in enumerate(lines) if line.split()[:1] in (["MOTION"], ["motion"])), None)
    if at is None:
        _parse_hierarchy(lines, source)  # a hierarchy error is the more useful message
        raise ValueError(f"{_where(source)}: no MOTION section after the hierarchy")
    c = _parse_hierarchy(lines[:at], source)
    if lines[at].split()[1:]:
        raise ValueError(f"{_where(source, at + 1)}: unexpected text after MOTION: {lines[at].strip()!r}")
    n_frames, frame_time, first = _motion_header(lines, at + 1, source)
    n_channels = sum(len(ch) for ch in c.channels)
    motion = _motion_rows(lines, first, n_frames, n_channels, source)
    return BvhClip(c.names, c.parents, np.asarray(c.offsets, float), c.channels, c.end_sites,
                   motion, frame_time, source)


def read_bvh(path: str | Path) -> BvhClip:
    """Parse a .bvh file (errors name the file; see parse_bvh)."""
    return parse_bvh(Path(path).read_text(), source=str(path))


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
