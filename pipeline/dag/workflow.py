"""Workflow files: TOML data naming stages, their configs and wiring; validated at load.

    [run]
    name = "demo"
    root = "runs/demo"        # store folder (relative paths are relative to the working directory)
    seed = 0

    [stages.bodies]           # a stage instance; its kind defaults to the table name
    count = 4                 # ...the stage's config fields...

    [stages.patterns]
    inputs = { bodies = "bodies" }   # optional: wire an input slot to another instance

Reserved keys in a stage table (the engine's, never part of a content key): `kind`, `inputs`,
`retries` (extra tries of a raising sample), `timeout_s` (wall-clock safety net of one attempt,
seconds: its expiry is a retryable failure) and `min_usable` (fraction of the stage's planned
samples that must end usable, else the run fails; default: at least one). Everything else is the
stage's config. Every error names the file, the key and the expected form.
"""
from __future__ import annotations

import dataclasses
import importlib
import tomllib
from pathlib import Path
from typing import Any, Literal

from .config import WorkflowError, build_config, doc_field
from .stage import Stage, registered
from .store import StoreError, check_stage_name


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunSettings:
    """The [run] table of a workflow file."""

    name: str = doc_field("name of the run, used in reports")
    root: str = doc_field("store folder of the run's artifacts; relative to the working directory")
    seed: int = doc_field("root seed; every sample's rng derives from (seed, stage, sample id)", 0)
    device: Literal["cpu", "cuda", "auto"] = doc_field("device for stages that can use a GPU", "cpu")
    modules: tuple[str, ...] = doc_field("extra Python modules that register stage kinds (plugins)", ())
    cache_dir: str = doc_field("folder of heavy builds reused across runs (the body model's ~1 GB build goes to "
                               "<cache_dir>/anny); relative to the working directory; empty: the project's "
                               ".cache/. Not part of any key", "")


@dataclasses.dataclass(frozen=True)
class StageSpec:
    """One stage instance of a workflow: its kind, config, input wiring and engine policies.

    timeout_s: wall-clock safety net of one attempt (None: none). min_usable: fraction of the
    planned samples that must end usable (None: at least one). Neither enters a content key.
    """

    name: str
    kind: type[Stage]
    config: Any
    inputs: dict[str, str]
    retries: int
    timeout_s: float | None = None
    min_usable: float | None = None


@dataclasses.dataclass(frozen=True)
class Workflow:
    path: Path
    run: RunSettings
    stages: dict[str, StageSpec]
    order: tuple[str, ...]  # topological: every stage after its inputs

    @property
    def root(self) -> Path:
        return Path(self.run.root)

    def upstream_closure(self, names: list[str]) -> list[str]:
        """`names` and every stage they depend on, in topological order."""
        want, todo = set(), list(names)
        while todo:
            n = todo.pop()
            if n not in want:
                want.add(n)
                todo.extend(self.stages[n].inputs.values())
        return [n for n in self.order if n in want]

    def downstream_closure(self, names: list[str]) -> list[str]:
        """`names` and every stage that depends on them, in topological order."""
        want = set(names)
        for n in self.order:
            if any(u in want for u in self.stages[n].inputs.values()):
                want.add(n)
        return [n for n in self.order if n in want]


#: Entry-point group through which installed packages contribute stage kinds: each entry names a
#: module whose import registers them (``@register``). The product's own stages come this way too
#: (pyproject.toml), so the engine names no stage module and a third-party package adds stages by
#: declaring ``[project.entry-points."nabc.stages"]`` in its own metadata.
STAGE_ENTRY_POINTS = "nabc.stages"


def import_stage_modules(modules: tuple[str, ...] = ()) -> dict[str, type[Stage]]:
    """Import every installed stage module (entry-point group STAGE_ENTRY_POINTS) and the
    workflow's extra `modules`; return the registry. WorkflowError when none is installed."""
    from importlib.metadata import entry_points

    found = entry_points(group=STAGE_ENTRY_POINTS)
    for ep in sorted(found, key=lambda e: e.name):
        importlib.import_module(ep.module)
    for m in modules:
        importlib.import_module(m)
    kinds = registered()
    if not kinds:
        raise WorkflowError(f"no stage kinds are installed (entry-point group {STAGE_ENTRY_POINTS!r} is empty): "
                            f"install the project into this environment (bash dev.sh setup, or pip install -e .)")
    return kinds


def _topological_order(path: Path, stages: dict[str, StageSpec]) -> tuple[str, ...]:
    order: list[str] = []
    state: dict[str, str] = {}

    def visit(n: str, trail: list[str]) -> None:
        if state.get(n) == "done":
            return
        if state.get(n) == "active":
            cycle = trail[trail.index(n):] + [n]
            raise WorkflowError(f"{path}: stages form a cycle: {' -> '.join(cycle)}; "
                                f"remove one of these 'inputs' wirings")
        state[n] = "active"
        for upstream in stages[n].inputs.values():
            visit(upstream, trail + [n])
        state[n] = "done"
        order.append(n)

    for n in stages:  # file order, so ties keep the author's order
        visit(n, [])
    return tuple(order)


def _stage_spec(path: Path, name: str, table: Any, kinds: dict[str, type[Stage]]) -> StageSpec:
    where = f"{path}: stages.{name}"
    try:
        check_stage_name(name, where)
    except StoreError as exc:
        raise WorkflowError(str(exc)) from None
    if not isinstance(table, dict):
        raise WorkflowError(f"{where}: expected a table [stages.{name}], got {table!r}")
    table = dict(table)
    kind_name = table.pop("kind", name)
    if kind_name not in kinds:
        raise WorkflowError(f"{where}.kind: unknown stage kind '{kind_name}'; known kinds: "
                            f"{', '.join(sorted(kinds)) or '(none)'} (plugins go in [run] modules)")
    kind = kinds[kind_name]
    wiring = table.pop("inputs", {})
    if not isinstance(wiring, dict) or not all(isinstance(v, str) for v in wiring.values()):
        raise WorkflowError(f"{where}.inputs: expected a table of slot = \"stage name\", got {wiring!r}")
    unknown = sorted(set(wiring) - set(kind.inputs))
    if unknown:
        raise WorkflowError(f"{where}.inputs: unknown slot(s) {', '.join(unknown)}; stage kind "
                            f"'{kind_name}' has slots: {', '.join(kind.inputs) or '(none)'}")
    inputs = {slot: wiring.get(slot, slot) for slot in kind.inputs}
    retries = table.pop("retries", kind.retries)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise WorkflowError(f"{where}.retries: expected an integer >= 0, got {retries!r}")
    timeout_s = table.pop("timeout_s", kind.timeout_s)
    if timeout_s is not None and not (_is_number(timeout_s) and timeout_s > 0):
        raise WorkflowError(f"{where}.timeout_s: expected a number of seconds > 0 (the wall-clock safety net "
                            f"of one attempt), got {timeout_s!r}")
    min_usable = table.pop("min_usable", None)
    if min_usable is not None and not (_is_number(min_usable) and 0 <= min_usable <= 1):
        raise WorkflowError(f"{where}.min_usable: expected a fraction from 0 to 1 of the stage's planned "
                            f"samples, got {min_usable!r}")
    config = build_config(kind.Config, table, where)
    return StageSpec(name=name, kind=kind, config=config, inputs=inputs, retries=retries,
                     timeout_s=None if timeout_s in (None, float("inf")) else float(timeout_s),  # inf: none
                     min_usable=None if min_usable is None else float(min_usable))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value == value  # not NaN


def load_workflow(path: Path | str) -> Workflow:
    """Read and validate a workflow file; raises `WorkflowError` naming the file and key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise WorkflowError(f"{path}: no such workflow file") from None
    except tomllib.TOMLDecodeError as exc:
        raise WorkflowError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"run", "stages"})
    if unknown:
        raise WorkflowError(f"{path}: unknown top-level table(s) {', '.join(unknown)}; "
                            f"a workflow has [run] and [stages.NAME] tables")
    if "run" not in data:
        raise WorkflowError(f"{path}: missing [run] table (with at least name and root)")
    run = build_config(RunSettings, data["run"], f"{path}: run")
    try:
        kinds = import_stage_modules(run.modules)
    except ImportError as exc:
        raise WorkflowError(f"{path}: run.modules: cannot import {exc.name!r}: {exc}") from None
    tables = data.get("stages", {})
    if not isinstance(tables, dict) or not tables:
        raise WorkflowError(f"{path}: no stages; add at least one [stages.NAME] table")
    stages = {name: _stage_spec(path, name, t, kinds) for name, t in tables.items()}
    for spec in stages.values():
        for slot, upstream in spec.inputs.items():
            if upstream not in stages:
                raise WorkflowError(
                    f"{path}: stages.{spec.name}.inputs.{slot}: needs stage '{upstream}', which this "
                    f"workflow does not define; add a [stages.{upstream}] table or wire the slot to "
                    f"one of: {', '.join(stages)}")
    return Workflow(path=path, run=run, stages=stages, order=_topological_order(path, stages))
