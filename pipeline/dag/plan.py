"""Planning: every sample of every stage with its content key, before anything runs.

Keys chain: a sample's key includes the keys of the upstream samples it reads, so a changed config
or upstream changes every key downstream of it, and only that work is redone.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from .config import config_to_data
from .keys import content_key
from .stage import Sample
from .store import Artifact, Store
from .workflow import Workflow


@dataclasses.dataclass(frozen=True)
class UpstreamRef:
    slot: str
    stage: str
    sample_id: str
    key: str


@dataclasses.dataclass(frozen=True)
class PlannedSample:
    stage: str
    sample: Sample
    key: str
    upstream: tuple[UpstreamRef, ...]


@dataclasses.dataclass
class Plan:
    workflow: Workflow
    samples: dict[str, list[PlannedSample]]  # stage -> samples, stages in topological order

    def lookup(self, stage: str, sample_id: str) -> PlannedSample:
        return self._index[(stage, sample_id)]

    def __post_init__(self) -> None:
        self._index = {(p.stage, p.sample.id): p for ps in self.samples.values() for p in ps}

    def task_counts(self) -> dict[str, int]:
        return {stage: len(ps) for stage, ps in self.samples.items()}


def _check_samples(stage: str, samples: list[Sample], upstream: dict[str, list[str]]) -> None:
    """A stage's sample list must have unique ids that read only existing upstream samples."""
    seen: set[str] = set()
    known = {slot: set(ids) for slot, ids in upstream.items()}
    for s in samples:
        if not isinstance(s, Sample) or not isinstance(s.id, str) or not s.id:
            raise ValueError(f"stage {stage}: samples() must return Sample objects with string ids, got {s!r}")
        if s.id in seen:
            raise ValueError(f"stage {stage}: duplicate sample id '{s.id}'")
        seen.add(s.id)
        for slot, ids in s.inputs.items():
            if slot not in known:
                raise ValueError(f"stage {stage}, sample {s.id}: unknown input slot '{slot}'")
            missing = [i for i in ids if i not in known[slot]]
            if missing:
                raise ValueError(f"stage {stage}, sample {s.id}: reads unknown {slot} samples {missing[:5]}")


def make_plan(workflow: Workflow, stages: list[str] | None = None) -> Plan:
    """Plan `stages` (default all) of `workflow`; they must be closed under their inputs."""
    names = workflow.order if stages is None else [n for n in workflow.order if n in set(stages)]
    out: dict[str, list[PlannedSample]] = {}
    keys: dict[tuple[str, str], str] = {}
    for name in names:
        spec = workflow.stages[name]
        upstream_ids = {slot: [p.sample.id for p in out[src]] for slot, src in spec.inputs.items()}
        samples = spec.kind().samples(spec.config, upstream_ids)
        _check_samples(name, samples, upstream_ids)
        config = config_to_data(spec.config)
        planned = []
        for s in samples:
            refs = tuple(UpstreamRef(slot, spec.inputs[slot], uid, keys[(spec.inputs[slot], uid)])
                         for slot, ids in sorted(s.inputs.items()) for uid in ids)
            material: dict[str, Any] = {
                "stage": name, "kind": spec.kind.name, "code_version": spec.kind.code_version,
                "config": config, "upstream": [[r.slot, r.key] for r in refs],
                "sample": s.id, "params": s.params, "seed": workflow.run.seed,
            }
            key = content_key(material)
            keys[(name, s.id)] = key
            planned.append(PlannedSample(stage=name, sample=s, key=key, upstream=refs))
        out[name] = planned
    return Plan(workflow=workflow, samples=out)


def is_current(store: Store, art: Artifact, failed_inputs_stale: bool) -> bool:
    """Whether a complete artifact is still current.

    An aggregate that ran while some inputs were unavailable lists them in `missing_inputs`. It is
    stale once one of them has succeeded since. While one has a failure record (it will be retried),
    the planner schedules the aggregate (`failed_inputs_stale=True`), and the task itself decides
    after the retries ran (`False`): so an input that fails again costs no recomputation.
    """
    for ref in art.manifest.get("missing_inputs", []):
        upstream = store.load(ref["stage"], ref["key"])
        if upstream is not None and upstream.ok:
            return False
        if upstream is None and failed_inputs_stale:
            return False
    return True


def is_complete(store: Store, p: PlannedSample, failed_inputs_stale: bool = True) -> Artifact | None:
    """The sample's artifact if it is complete and current (see `is_current`), else None."""
    art = store.load(p.stage, p.key)
    if art is None or not is_current(store, art, failed_inputs_stale):
        return None
    return art
