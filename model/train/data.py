"""The training-data contract: what each stage reads, as plain dict samples.

A data source is any object with (see ``TrainingData``):

    identities: list[str]      names of the training identities (identity code table order)
    garments:   list[str]      names of the training garments   (clothing code table order)
    stage(name, points) -> Iterable[dict] | None   an endless iterable (e.g. a torch
                      IterableDataset) of samples of that stage, or None when it has no data;
                      points = {point group: requested count} (a hint, see POINT_GROUPS)
                      optional keyword stream: int (data-parallel training gives rank k
                      stream k): an independent random stream; stream 0 is the default one.
    rank, world_size: int      optional: a source that splits its data across the ranks itself
                      (e.g. by shard) says whose share it serves; matching the run's, its
                      stream is used as it is. Any other source is interleaved (rank k takes
                      every world-th sample).
    records_of(name, max_bytes) -> list[dict] | None   optional: the stage's whole-object records
                      (every point; any count per record), or None when it has none or they
                      would take more than max_bytes: the trainer may hold them on the device
                      and draw its batches there (``model.train.resident``).

One sample = one object (one identity, one garment, one shaped body, one posed body), with N
points drawn from it. The trainer stacks B samples of a stage into a batch, so within a stage
every sample must have the same N per point group (below). Arrays may be numpy or torch; floats
are float32, indices int64, metres and radians. All points are in the canonical frame (Anny's
rest A-pose, Z up, -Y forward) unless said otherwise; shaped/posed points are in the same frame
as the ``rest_joints`` they come with.

identity   (identity SDF, canonical mean-shape body of one identity)
    "object"    int64 ()       identity index into ``identities``
    "points"    float32 (N, 3) query points
    "sdf"       float32 (N,)   signed distance to the skin (Anny shell), < 0 inside
    "normals"   float32 (N, 3) optional: unit gradient of the true SDF at the point (the surface
                               normal on the surface; sign-adjusted unit vector from the closest
                               point elsewhere)
clothing   (clothing UDF, one garment on the mean-shape body)
    "object"    int64 ()       garment index into ``garments``
    "identity"  int64 ()       identity index, required iff ModelConfig.clothing reads identity
    "points"    float32 (N, 3) query points
    "udf"       float32 (N,)   unsigned distance to the garment, clipped at 0.1 m
    "grad"      float32 (N, 3) unit vector from the closest garment point (zeros on the surface)
shape      (shape deformation: corresponding points of the mean-shape and a shaped body)
    "points_mean"   float32 (N, 3) points at the mean shape (rest pose)
    "points_shaped" float32 (N, 3) the same points on the body of shape beta_s (rest pose)
    "beta_s"        float32 (6,)   the shape (model.body.spaces.SHAPE_LABELS), in [0, 1]
skinning   (skinning field)
    "points"    float32 (N, 3) canonical points (body vertices, garment points near the body)
    "weights"   float32 (N, 20) skinning weights over model.body.spaces.POSE_JOINTS, rows sum 1
pose       (pose displacement: canonical <-> posed correspondences of one clothed body)
    "identity"      int64 ()        identity index
    "garment"       int64 ()        garment index
    "beta_s"        float32 (6,)    shape
    "theta"         float32 (20, 3) pose, axis-angles (rad) of POSE_JOINTS
    "rest_joints"   float32 (20, 3) rest joints of the body of shape beta_s
    "x_c"           float32 (N, 3)  canonical points (mean shape, rest pose)
    "x_p"           float32 (N, 3)  where they are on the posed, shaped body
    "garment_mask"  bool (N,)       True where x_c is a garment point (collision applies)
    "x_u"           float32 (N, 3)  optional: where the posed point is unposed by reverse LBS (rest
                                    pose, shape beta_s; the target of x_s: the pose's folds
                                    before skinning)
    optional, posed-space UDF queries (both or none):
    "query_p"       float32 (M, 3)  posed-space points near the posed clothed body
    "query_udf"     float32 (M,)    their exact unsigned distance to it (clipped)
    optional, for the UDF-consistency term (all three or none):
    "udf_points"    float32 (M, 3)  canonical query points near the garment
    "udf"           float32 (M,)    their unsigned distance to the canonical garment
    "surface_p"     float32 (K, 3)  points on the posed garment

``POINT_GROUPS`` lists, per stage, the keys that share a point count (drawn together).
"""
from __future__ import annotations

from typing import Any, Iterable, Iterator, Mapping, Protocol, Sequence

import numpy as np
import torch
from torch.utils.data import IterableDataset

STAGES: tuple[str, ...] = ("identity", "clothing", "shape", "skinning", "pose")

# key -> (trailing shape, kind); None in a shape = the group's point count.
SCHEMA: dict[str, dict[str, tuple[tuple, str]]] = {
    "identity": {"object": ((), "int"), "points": ((None, 3), "float"), "sdf": ((None,), "float"),
                 "normals": ((None, 3), "float")},
    "clothing": {"object": ((), "int"), "identity": ((), "int"), "points": ((None, 3), "float"),
                 "udf": ((None,), "float"), "grad": ((None, 3), "float")},
    "shape": {"points_mean": ((None, 3), "float"), "points_shaped": ((None, 3), "float"),
              "beta_s": ((6,), "float"), "object": ((), "int")},
    "skinning": {"points": ((None, 3), "float"), "weights": ((None, 20), "float")},
    "pose": {"identity": ((), "int"), "garment": ((), "int"), "beta_s": ((6,), "float"),
             "theta": ((20, 3), "float"), "rest_joints": ((20, 3), "float"),
             "x_c": ((None, 3), "float"), "x_p": ((None, 3), "float"),
             "garment_mask": ((None,), "bool"), "x_u": ((None, 3), "float"),
             "query_p": ((None, 3), "float"), "query_udf": ((None,), "float"), "udf_points": ((None, 3), "float"),
             "udf": ((None,), "float"), "surface_p": ((None, 3), "float")},
}
REQUIRED: dict[str, tuple[str, ...]] = {
    "identity": ("object", "points", "sdf"),
    "clothing": ("object", "points", "udf", "grad"),
    "shape": ("points_mean", "points_shaped", "beta_s"),
    "skinning": ("points", "weights"),
    "pose": ("identity", "garment", "beta_s", "theta", "rest_joints", "x_c", "x_p", "garment_mask"),
}
POINT_GROUPS: dict[str, dict[str, tuple[str, ...]]] = {
    "identity": {"points": ("points", "sdf", "normals")},
    "clothing": {"points": ("points", "udf", "grad")},
    "shape": {"points": ("points_mean", "points_shaped")},
    "skinning": {"points": ("points", "weights")},
    "pose": {"x_c": ("x_c", "x_p", "garment_mask", "x_u"), "query_p": ("query_p", "query_udf"),
             "udf_points": ("udf_points", "udf"),
             "surface_p": ("surface_p",)},
}


class DataError(ValueError):
    """A sample breaks the contract; the message names the stage, the key and the problem."""


class TrainingData(Protocol):
    identities: list[str]
    garments: list[str]

    def stage(self, name: str, points: Mapping[str, int] | None = None
              ) -> Iterable[Mapping[str, Any]] | None:
        """Endless samples of a stage, or None. ``points`` asks for that many points per point
        group ({group: n}, groups of ``POINT_GROUPS``); a source may give more (the trainer cuts
        groups down) but not fewer than the stage needs to batch. A source may also accept
        ``stream: int`` (see the module docstring)."""


def check_sample(stage: str, sample: Mapping[str, Any]) -> None:
    """Raise DataError unless ``sample`` follows the stage's contract (keys, shapes, kinds)."""
    if stage not in SCHEMA:
        raise DataError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")
    missing = [k for k in REQUIRED[stage] if k not in sample]
    if missing:
        raise DataError(f"{stage} sample lacks {missing}; it has {sorted(sample)}")
    counts: dict[str, int] = {}
    for key, value in sample.items():
        if key not in SCHEMA[stage]:
            continue  # extra keys are carried along, unused
        shape, _ = SCHEMA[stage][key]
        got = tuple(np.shape(value))
        if len(got) != len(shape) or any(s is not None and s != g for s, g in zip(shape, got)):
            raise DataError(f"{stage}[{key!r}]: shape {got}, expected {shape} (None = point count)")
        for group, keys in POINT_GROUPS[stage].items():
            if key in keys:
                if counts.setdefault(group, got[0]) != got[0]:
                    raise DataError(f"{stage}[{key!r}]: {got[0]} points, but its group {keys} has {counts[group]}")


def collate(samples: Sequence[Mapping[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack B samples into a batch: every key gets a leading batch axis (B, ...)."""
    keys = set(samples[0])
    for s in samples[1:]:
        if set(s) != keys:
            raise DataError(f"samples of one batch have different keys: {sorted(keys)} vs {sorted(s)}")
    return {k: torch.stack([torch.as_tensor(np.asarray(s[k]) if not torch.is_tensor(s[k]) else s[k])
                            for s in samples]) for k in sorted(keys)}


class RecordSampler(IterableDataset):
    """Endless samples from whole-object records held in memory: each draw picks a record
    uniformly and a random subset of each point group (with replacement if it is small).

    Args:
        stage: the stage name (sets the point groups).
        records: dicts of arrays, one per object, following the contract but with every point
            of the object (any count per record).
        points: {group: points per sample}, e.g. {"points": 4096}; groups not listed keep
            min(len, 1024) points.
        seed: seed of the sampler's own numpy Generator (no global random state); an int or a
            sequence of ints (numpy SeedSequence entropy, e.g. (seed, stream)).
    """

    def __init__(self, stage: str, records: Sequence[Mapping[str, np.ndarray]],
                 points: Mapping[str, int], seed: int | Sequence[int]) -> None:
        super().__init__()
        if not records:
            raise DataError(f"{stage}: no records")
        self.stage, self.records, self.points, self.seed = stage, list(records), dict(points), seed

    def _draw(self, rng: np.random.Generator, record: Mapping[str, np.ndarray]) -> dict[str, Any]:
        out = {k: v for k, v in record.items()}
        for group, keys in POINT_GROUPS[self.stage].items():
            present = [k for k in keys if k in record]
            if not present:
                continue
            total = len(record[present[0]])
            n = self.points.get(group, min(total, 1024))
            pick = rng.choice(total, size=n, replace=n > total)
            for k in present:
                out[k] = np.take(record[k], pick, axis=0)  # = record[k][pick], ~4x faster on rows
        return out

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return self.segment_stream(0)

    def segment_stream(self, segment: int) -> Iterator[dict[str, Any]]:
        """The draws of training segment `segment` (the steps between two checkpoints): their
        own Generator, so that a run resumed at a checkpoint draws what an uninterrupted one does.
        Segment 0 is the plain stream."""
        seed = self.seed if segment == 0 else [*np.atleast_1d(self.seed).tolist(), 1_000_003, segment]
        rng = np.random.default_rng(seed)
        while True:
            yield self._draw(rng, self.records[rng.integers(len(self.records))])


class MemoryData:
    """A ``TrainingData`` over in-memory records per stage (tests, the demo, .npz folders)."""

    def __init__(self, identities: list[str], garments: list[str],
                 records: Mapping[str, Sequence[Mapping[str, np.ndarray]]]) -> None:
        self.identities, self.garments = list(identities), list(garments)
        self.records = {k: list(v) for k, v in records.items() if v}
        for stage, recs in self.records.items():
            for r in recs:
                check_sample(stage, r)
        self.seed = 0

    def stage(self, name: str, points: Mapping[str, int] | None = None, stream: int = 0
              ) -> Iterable[Mapping[str, Any]] | None:
        """A RecordSampler of the stage's records; stream k > 0 draws from seed (seed, k)."""
        if name not in self.records:
            return None
        return RecordSampler(name, self.records[name], points or {}, self.seed if stream == 0 else (self.seed, stream))

    def records_of(self, name: str, max_bytes: float | None = None) -> list[dict] | None:
        """The stage's records (see the module docstring's ``records_of``), or None."""
        recs = self.records.get(name)
        if not recs or (max_bytes is not None and sum(np.asarray(v).nbytes for r in recs for v in r.values()) > max_bytes):
            return None
        return recs


def save_npz_folder(data: MemoryData, root: str) -> None:
    """Write records as <root>/<stage>/<k>.npz plus <root>/names.json (see ``load_npz_folder``)."""
    import json
    from pathlib import Path

    root_p = Path(root)
    root_p.mkdir(parents=True, exist_ok=True)
    for stage, recs in data.records.items():
        (root_p / stage).mkdir(exist_ok=True)
        for k, r in enumerate(recs):
            np.savez(root_p / stage / f"{k:05d}.npz", **{n: np.asarray(v) for n, v in r.items()})
    (root_p / "names.json").write_text(json.dumps({"identities": data.identities, "garments": data.garments}))


def load_npz_folder(root: str) -> MemoryData:
    """Records from <root>/names.json and <root>/<stage>/*.npz (one whole object per file)."""
    import json
    from pathlib import Path

    root_p = Path(root)
    names_file = root_p / "names.json"
    if not names_file.is_file():
        raise DataError(f"{root}: no names.json; expected <root>/names.json and <root>/<stage>/*.npz")
    names = json.loads(names_file.read_text())
    records = {}
    for stage in STAGES:
        files = sorted((root_p / stage).glob("*.npz"))
        records[stage] = []
        for f in files:
            with np.load(f, allow_pickle=False) as z:
                records[stage].append({k: z[k] for k in z.files})
    return MemoryData(names["identities"], names["garments"], records)
