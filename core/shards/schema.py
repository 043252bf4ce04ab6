"""The shard schema (version 3: pose records also carry each point unposed by reverse LBS; 2: the
mean-shape points and rest joints): record kinds, their fields, dtypes, shapes and value rules.

A record is one sample of one kind (e.g. the SDF samples of one identity body). Its fields belong
to a group: "points" and "queries" fields have a leading axis of the record's point (query) count
(varying per record), "record" fields one fixed-shape value per record. Every record also has
the labels `LABELS` (int32 codes into the dataset's vocabularies, -1 = not applicable).

Rules checked by `verify` and on write: "finite" (no NaN/Inf), "unit" (rows of norm 1 +- 1e-3),
"udf" (0 <= value <= the kind's clip parameter), "simplex" (>= 0, rows sum to 1 +- 1e-3),
"group" (uint8 codes, any), "part:K" (codes 0..K-1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMAT = "nabc-shards"
SCHEMA_VERSION = 3
LABELS = ("identity", "shape", "garment", "pose")
GROUPS = ("points", "queries", "record")
N_JOINTS = 20  # model.body.spaces.POSE_JOINTS
N_SHAPE = 6    # model.body.spaces.SHAPE_LABELS


@dataclass(frozen=True)
class FieldSpec:
    """name; dtype (numpy name); shape: trailing shape after the group axis (the full shape for
    a "record" field); group (GROUPS); rule (see the module doc); doc."""

    name: str
    dtype: str
    shape: tuple[int, ...]
    group: str
    rule: str
    doc: str


@dataclass(frozen=True)
class RecordKind:
    """A record layout: name, fields, doc and the parameters its rules need (e.g. clip)."""

    name: str
    fields: tuple[FieldSpec, ...]
    doc: str
    params: tuple[str, ...] = ()

    def field(self, name: str) -> FieldSpec:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"kind {self.name!r} has no field {name!r}")

    @property
    def groups(self) -> tuple[str, ...]:
        return tuple(g for g in GROUPS[:2] if any(f.group == g for f in self.fields))


def _f(name, dtype, shape, group, rule, doc) -> FieldSpec:
    return FieldSpec(name, dtype, tuple(shape), group, rule, doc)


P, Q, R = "points", "queries", "record"
KINDS: dict[str, RecordKind] = {k.name: k for k in (
    RecordKind("identity_sdf", (
        _f("points", "float32", (3,), P, "finite", "query points (m), mean-shape identity body frame"),
        _f("sdf", "float32", (), P, "finite", "signed distance (m), negative inside"),
        _f("gradient", "float32", (3,), P, "unit", "unit gradient of the SDF"),
        _f("group", "uint8", (), P, "group", "0 surface, 1+k near sigma k, 255 uniform"),
    ), "SDF samples of one mean-shape identity body"),
    RecordKind("clothing_udf", (
        _f("points", "float32", (3,), P, "finite", "query points (m), mean-shape garment frame"),
        _f("udf", "float32", (), P, "udf", "unsigned distance (m), clipped at params.clip"),
        _f("gradient", "float32", (3,), P, "unit", "unit vector from the closest point (triangle normal on it)"),
        _f("group", "uint8", (), P, "group", "0 surface, 1+k near sigma k, 253 near the body, 255 uniform"),
    ), "UDF samples of one garment on the mean shape", ("clip",)),
    RecordKind("shape_pairs", (
        _f("mean", "float32", (3,), P, "finite", "points on/near the mean body and garment (m)"),
        _f("shaped", "float32", (3,), P, "finite", "the same points on the shaped body and garment (m)"),
        _f("part", "uint8", (), P, "part:3", "0 body surface, 1 near body, 2 garment"),
        _f("beta_s", "float32", (N_SHAPE,), R, "finite", "the shape's phenotypes"),
    ), "shape correspondences of one (body shape, garment)"),
    RecordKind("skinning", (
        _f("points", "float32", (3,), P, "finite", "points near the canonical body (m)"),
        _f("weights", "float32", (N_JOINTS,), P, "simplex", "skinning weights over the pose joints"),
        _f("group", "uint8", (), P, "group", "0 surface, 1+k near sigma k, 254 garment"),
    ), "skinning samples of one body (and garment)"),
    RecordKind("pose", (
        _f("canonical", "float32", (3,), P, "finite", "x^c on the canonical body-with-shape / garment (m)"),
        _f("posed", "float32", (3,), P, "finite", "x^p the same points posed (m)"),
        _f("mean", "float32", (3,), P, "finite", "the same material points at the mean shape, rest pose (m)"),
        _f("unposed", "float32", (3,), P, "finite", "the same points of the posed drape unposed by reverse LBS "
           "(rest pose, the body's shape: the garment's pose-dependent folds in the canonical pose; body points "
           "as canonical) (m)"),
        _f("part", "uint8", (), P, "part:2", "0 body, 1 garment"),
        _f("query", "float32", (3,), Q, "finite", "posed-space UDF query points (m)"),
        _f("query_udf", "float32", (), Q, "udf", "UDF of the posed surface, clipped at params.clip"),
        _f("query_gradient", "float32", (3,), Q, "unit", "its unit gradient"),
        _f("query_group", "uint8", (), Q, "group", "0 surface, 1+k near sigma k, 255 uniform"),
        _f("theta", "float32", (N_JOINTS, 3), R, "finite", "the pose (axis-angle per pose joint, rad)"),
        _f("beta_s", "float32", (N_SHAPE,), R, "finite", "the body's phenotypes"),
        _f("rest_joints", "float32", (N_JOINTS, 3), R, "finite", "the body's rest joints (m), in the frame of canonical"),
    ), "pose correspondences and posed UDF queries of one (body, garment, pose)", ("clip",)),
)}


class SchemaError(ValueError):
    """Arrays do not match their record kind; the message names the field and the problem."""


def kind(name: str) -> RecordKind:
    if name not in KINDS:
        raise SchemaError(f"unknown record kind {name!r}; known: {', '.join(KINDS)}")
    return KINDS[name]


def group_counts(rk: RecordKind, arrays: dict[str, np.ndarray]) -> dict[str, int]:
    """Per-group lengths of one record's arrays, checking names, dtypes and shapes."""
    missing = [f.name for f in rk.fields if f.name not in arrays]
    extra = [k for k in arrays if k not in {f.name for f in rk.fields}]
    if missing or extra:
        raise SchemaError(f"{rk.name}: missing fields {missing}, unknown fields {extra}")
    counts: dict[str, int] = {}
    for f in rk.fields:
        a = np.asarray(arrays[f.name])
        if a.dtype != np.dtype(f.dtype):
            raise SchemaError(f"{rk.name}.{f.name}: dtype {a.dtype}, expected {f.dtype}")
        trailing = a.shape if f.group == R else a.shape[1:]
        if tuple(trailing) != f.shape or (f.group != R and a.ndim != len(f.shape) + 1):
            raise SchemaError(f"{rk.name}.{f.name}: shape {a.shape}, expected "
                              f"{f.shape if f.group == R else ('N',) + f.shape}")
        if f.group != R:
            if counts.setdefault(f.group, len(a)) != len(a):
                raise SchemaError(f"{rk.name}.{f.name}: {len(a)} rows, but other {f.group} fields have "
                                  f"{counts[f.group]}")
    return counts


def rule_violations(f: FieldSpec, a: np.ndarray, params: dict) -> list[str]:
    """Human-readable violations of a field's rule by its values a (..., *shape)."""
    out = []
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        out.append(f"{int((~np.isfinite(a)).sum())} non-finite values")
        a = np.where(np.isfinite(a), a, 0)
    if f.rule == "unit" and len(a):
        err = np.abs(np.linalg.norm(a.astype(np.float64), axis=-1) - 1)
        if err.max() > 1e-3:
            out.append(f"{int((err > 1e-3).sum())} gradients not unit length (worst |norm - 1| {err.max():.3g})")
    elif f.rule == "udf" and len(a):
        clip = float(params.get("clip", np.inf))
        if a.min() < 0 or a.max() > clip * (1 + 1e-6):
            out.append(f"values outside [0, clip={clip}]: min {a.min():.4g}, max {a.max():.4g}")
    elif f.rule == "simplex" and len(a):
        s = np.abs(a.astype(np.float64).sum(-1) - 1)
        if a.min() < 0 or s.max() > 1e-3:
            out.append(f"weights not a partition of unity (min {a.min():.3g}, worst |sum - 1| {s.max():.3g})")
    elif f.rule.startswith("part:") and len(a):
        k = int(f.rule.split(":")[1])
        if a.max() >= k:
            out.append(f"part codes up to {int(a.max())}, expected < {k}")
    return out
