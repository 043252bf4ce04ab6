"""Which bodies a `bodies` stage makes: the plan (ids, grid cells) and the parameter draws.

Modes:
- random:   `count` bodies, shape and identity drawn per body;
- grid:     `identities` x `shapes` bodies; identity k is the same in every cell of row k and shape
            m the same in every cell of column m, so the two spaces can be disentangled;
- explicit: the listed bodies, phenotypes and identity values given.
`genders` (optional) cycles the gender phenotype through fixed values (Anny: 0 = male, 1 = female;
e.g. [0, 1]: alternately male and female), overriding its range.
"""
from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from core.config import doc_field
from model.body import spaces
from pipeline.dag.stage import Sample

#: Adult bodies by default (Anny's age: 0 baby, 1/3 child, 2/3 young adult, 1 old); the other
#: phenotypes stay off their extremes, where Anny's blendshapes grow implausible. Height 0.25-0.6
#: gives about 1.55-1.95 m for men and 1.45-1.80 m for women at adult ages (measured on Anny 0.6.2).
DEFAULT_SHAPE_RANGES = {"gender": (0.0, 1.0), "age": (0.6, 0.95), "muscle": (0.2, 0.8),
                        "weight": (0.2, 0.8), "height": (0.25, 0.6), "proportions": (0.2, 0.8)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExplicitBody:
    """One listed body: phenotypes {label: value in [0,1]} (missing: 0.5) and identity
    {label: value in [-1,1]} (missing: 0)."""

    shape: dict[str, float] = doc_field("phenotypes by label, e.g. {height = 0.7}", default_factory=dict)
    identity: dict[str, float] = doc_field("identity targets by label (see model.body.spaces)", default_factory=dict)


@dataclasses.dataclass(frozen=True, kw_only=True)
class BodySampling:
    """How bodies are chosen (the `bodies` stage's config inherits these keys)."""

    mode: Literal["random", "grid", "explicit"] = doc_field("random | grid | explicit", "random")
    count: int = doc_field("random mode: number of bodies", 4)
    identities: int = doc_field("grid mode: number of identities K (rows)", 2)
    shapes: int = doc_field("grid mode: number of shapes M (columns)", 2)
    bodies: tuple[ExplicitBody, ...] = doc_field("explicit mode: the bodies ([[stages.bodies.bodies]] tables)", ())
    shape_ranges: dict[str, tuple[float, float]] = doc_field(
        "phenotype label -> [lo, hi] in [0,1]; labels not given use the adult defaults", default_factory=dict)
    distribution: Literal["uniform", "normal"] = doc_field(
        "phenotype draws: uniform in the range, or normal at its centre (sd = range/4), clipped", "uniform")
    genders: tuple[float, ...] = doc_field("if given, body n gets gender genders[n % len] (0 male, 1 female)", ())
    identity_scale: float = doc_field("identity values are uniform in [-s, s], s in [0, 1]", 0.5)

    def __post_init__(self) -> None:
        for name in ("count", "identities", "shapes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.mode == "explicit" and not self.bodies:
            raise ValueError("mode 'explicit' needs at least one [[stages.bodies.bodies]] table")
        unknown = sorted(set(self.shape_ranges) - set(spaces.SHAPE_LABELS))
        if unknown:
            raise ValueError(f"shape_ranges: unknown label(s) {unknown}; labels: {list(spaces.SHAPE_LABELS)}")
        for label, (lo, hi) in self.shape_ranges.items():
            if not 0.0 <= lo <= hi <= 1.0:
                raise ValueError(f"shape_ranges.{label}: need 0 <= lo <= hi <= 1, got [{lo}, {hi}]")
        if any(not 0.0 <= g <= 1.0 for g in self.genders):
            raise ValueError(f"genders must lie in [0, 1], got {list(self.genders)}")
        if not 0.0 <= self.identity_scale <= 1.0:
            raise ValueError(f"identity_scale must lie in [0, 1], got {self.identity_scale}")
        for i, b in enumerate(self.bodies):  # the body model's own checks, with its messages
            try:
                spaces.shape_vector(b.shape)
                spaces.identity_vector(b.identity)
            except ValueError as exc:
                raise ValueError(f"bodies[{i}]: {exc}") from None


def plan_bodies(cfg: BodySampling) -> list[Sample]:
    """The samples of a bodies stage; params carry the ids that tie grid cells together."""
    if cfg.mode == "random":
        return [Sample(id=f"body{n:04d}", params={"n": n, "identity_id": n, "shape_id": n}) for n in range(cfg.count)]
    if cfg.mode == "grid":
        return [Sample(id=f"id{k:03d}_shape{m:03d}",
                       params={"n": k * cfg.shapes + m, "identity_id": k, "shape_id": m})
                for k in range(cfg.identities) for m in range(cfg.shapes)]
    return [Sample(id=f"body{n:04d}", params={"n": n, "identity_id": n, "shape_id": n}) for n in range(len(cfg.bodies))]


def _draw_shape(cfg: BodySampling, rng: np.random.Generator, n: int) -> np.ndarray:
    ranges = {**DEFAULT_SHAPE_RANGES, **cfg.shape_ranges}
    lo, hi = np.array([ranges[label] for label in spaces.SHAPE_LABELS], float).T
    if cfg.distribution == "uniform":
        beta = rng.uniform(lo, hi)
    else:
        beta = np.clip(rng.normal((lo + hi) / 2, (hi - lo) / 4), lo, hi)
    if cfg.genders:
        beta[spaces.SHAPE_LABELS.index("gender")] = cfg.genders[n % len(cfg.genders)]
    return beta


def draw_parameters(cfg: BodySampling, params: dict, rng: np.random.Generator,
                    shared_rng) -> tuple[np.ndarray, np.ndarray]:
    """(beta_s (6,), beta_i (K,)) of one body.

    rng: the sample's own generator; shared_rng(stream): a generator shared across samples, used
    in grid mode so that identity k and shape m are the same wherever they appear.
    """
    if cfg.mode == "explicit":
        b = cfg.bodies[params["n"]]
        return spaces.shape_vector(b.shape), spaces.identity_vector(b.identity)
    if cfg.mode == "grid":
        shape_rng, id_rng = shared_rng(f"shape/{params['shape_id']}"), shared_rng(f"identity/{params['identity_id']}")
    else:
        shape_rng = id_rng = rng
    beta_s = _draw_shape(cfg, shape_rng, params["shape_id"])
    beta_i = spaces.sample_identities(id_rng, 1, cfg.identity_scale)[0]
    return beta_s, beta_i
