"""The `nabc` command line: `nabc data ...` runs the dataset DAG, `nabc model ...` the model, `nabc blender ...`
makes files for the Blender add-on."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False,
                  help="neural-abc: open clothed-human data synthesis and four-space implicit models.")
data = typer.Typer(no_args_is_help=True, add_completion=False, help="Dataset DAG: run, inspect and verify.")
app.add_typer(data, name="data")
# the model half: `nabc model train | generate | interpolate | edit | animate`
from .model_cli import app as _model_app

app.add_typer(_model_app, name="model", help="The four-space implicit model: train, generate, interpolate, edit, animate.")
# the Blender side: `nabc blender body | garment | dress | pose | build-addon` (files for the add-on)
from .blender.cli import app as _blender_app

app.add_typer(_blender_app, name="blender", help="Blender: rigged bodies, garments, drapes, poses; the add-on's zip.")

WorkflowArg = Annotated[Path, typer.Argument(help="workflow TOML file, e.g. workflows/demo.toml")]


def _fail(message: str, code: int = 2) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


def _load(path: Path, root: Path | None):
    import dataclasses

    from .dag import WorkflowError, load_workflow

    try:
        wf = load_workflow(path)
    except WorkflowError as exc:
        _fail(str(exc))
    if root is not None:
        wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(root)))
    return wf


@data.command("run")
def data_run(
    workflow: WorkflowArg,
    scheduler: Annotated[str | None, typer.Option(help="address of an existing dask scheduler, e.g. tcp://host:8786")] = None,
    workers: Annotated[int | None, typer.Option(help="LocalCluster CPU worker processes (default: CPU count)")] = None,
    gpus: Annotated[int | None, typer.Option(help="LocalCluster GPU workers, one per GPU, each pinned to it "
                                                     "([run] device cuda; default: every visible GPU)")] = None,
    only: Annotated[list[str] | None, typer.Option(help="run this stage and what it needs (repeatable)")] = None,
    force: Annotated[list[str] | None, typer.Option(help="recompute this stage even where complete (repeatable)")] = None,
    root: Annotated[Path | None, typer.Option(help="store folder; overrides [run] root")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="plan only: task counts per stage, nothing runs")] = False,
    progress: Annotated[bool, typer.Option(help="progress bars per stage")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="print the JSON report instead of the table")] = False,
    strict: Annotated[bool, typer.Option(help="exit 1 if any sample failed, even where its stage has enough usable ones")] = False,
    tls_ca_file: Annotated[str | None, typer.Option(help="--scheduler tls://...: the CA file (PEM) that signed the "
                                                          "scheduler's certificate")] = None,
    tls_cert: Annotated[str | None, typer.Option(help="--scheduler tls://...: this client's certificate (PEM)")] = None,
    tls_key: Annotated[str | None, typer.Option(help="--scheduler tls://...: this client's private key (PEM)")] = None,
    dashboard_address: Annotated[str, typer.Option(help="LocalCluster dashboard address; loopback unless you "
                                                        "ask otherwise (e.g. 0.0.0.0:8787), '' for none")] = "127.0.0.1:0",
) -> None:
    """Run or resume WORKFLOW: complete work is skipped, failures are recorded and the run goes on.

    Exit 1 when a stage that ran ends with nothing usable (or fewer than its min_usable share) or a
    sample timed out (retryable: run again); the reasons are printed last.
    """
    from .dag import RunError, RunOptions, run_workflow
    from .dag.report import errors_text, summary_text

    wf = _load(workflow, root)
    if wf.run.modules:  # plugins run code: say so, every time
        typer.echo(f"{workflow}: [run] modules imported (plugin code runs in this process and the workers): "
                   f"{', '.join(wf.run.modules)}", err=True)
    opts = RunOptions(scheduler=scheduler, workers=workers, gpus=gpus, only=tuple(only or ()), force=tuple(force or ()),
                      progress=progress, dry_run=dry_run, tls_ca_file=tls_ca_file, tls_cert=tls_cert, tls_key=tls_key,
                      dashboard_address=dashboard_address)
    try:
        report = run_workflow(wf, opts)
    except RunError as exc:
        _fail(str(exc))
    typer.echo(json.dumps(report, indent=1) if as_json else summary_text(report))
    if report["errors"]:  # a degraded run is a failed run: say why, on stderr, and exit non-zero
        typer.secho(errors_text(report), fg=typer.colors.RED, err=True)
        raise typer.Exit(1)
    if strict and any(row["failed"] or row["timed_out"] for row in report["stages"].values()):
        raise typer.Exit(1)


@data.command("status")
def data_status(
    workflow: WorkflowArg,
    root: Annotated[Path | None, typer.Option(help="store folder; overrides [run] root")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Show, per stage, how many samples are complete, rejected, failed, timed out (with reasons) or pending."""
    from .dag.report import status_text, store_status

    status = store_status(_load(workflow, root))
    typer.echo(json.dumps(status, indent=1) if as_json else status_text(status))


@data.command("verify")
def data_verify(
    dataset: Annotated[Path, typer.Argument(help="a shard dataset folder (with index.json), or a workflow TOML "
                                                 "whose `shards` stages' datasets are checked")],
    root: Annotated[Path | None, typer.Option(help="with a workflow: store folder; overrides [run] root")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Check a shard dataset: checksums, schema, NaN and range checks; names each bad shard. Exit 1 if bad."""
    from core.shards import verify_dataset

    folders = _datasets_of(dataset, root) if dataset.suffix == ".toml" else [dataset]
    reports = [verify_dataset(f) for f in folders]
    if as_json:
        typer.echo(json.dumps([r.to_dict() for r in reports] if len(reports) > 1 else reports[0].to_dict(), indent=1))
    else:
        for r in reports:
            typer.echo(r.summary())
    if not all(r.ok for r in reports):
        raise typer.Exit(1)


def _datasets_of(workflow: Path, root: Path | None) -> list[Path]:
    """The dataset folders of a workflow's finished `shards` stages (an error if there are none)."""
    from .dag.report import stage_outputs
    from .shards.artifact import dataset_path
    from .shards.stage import Shards

    wf = _load(workflow, root)
    names = [n for n, spec in wf.stages.items() if spec.kind is Shards]
    if not names:
        _fail(f"{workflow}: no stage of kind 'shards'; give a dataset folder instead")
    folders = [dataset_path(a) for n in names for a in stage_outputs(wf, n)]
    if not folders:
        _fail(f"{workflow}: stage(s) {', '.join(names)} have no finished dataset under {wf.root}; "
              f"run `nabc data run {workflow}` first")
    return folders


@data.command("outputs")
def data_outputs(
    workflow: WorkflowArg,
    stage: Annotated[str, typer.Argument(help="a stage of the workflow, e.g. train")],
    root: Annotated[Path | None, typer.Option(help="store folder; overrides [run] root")] = None,
) -> None:
    """Print the folders of a stage's finished samples (current for the workflow as it is now)."""
    from .dag.report import stage_outputs

    wf = _load(workflow, root)
    try:
        arts = stage_outputs(wf, stage)
    except KeyError as exc:
        _fail(str(exc.args[0]))
    if not arts:
        _fail(f"stage {stage} has no finished samples under {wf.root}; run `nabc data run {workflow}` first", 1)
    for a in arts:
        typer.echo(f"{a.sample_id}\t{a.path}")


@data.command("gc")
def data_gc(
    workflows: Annotated[list[Path], typer.Argument(help="the workflow TOML file(s) whose store this is; list every "
                                                         "workflow that writes into the same [run] root")],
    root: Annotated[Path | None, typer.Option(help="store folder; overrides [run] root")] = None,
    yes: Annotated[bool, typer.Option("--yes", help="remove the entries listed (default: only list them)")] = False,
) -> None:
    """List (default) or remove (--yes) what no current key of the workflows references: old keys'
    samples, their failure records and logs, killed runs' temp folders, stages no workflow defines.
    A complete current sample is never touched; removal holds the store's run lock."""
    from .dag.gc import find_garbage, remove_garbage
    from .dag.runner import RunError, run_lock
    from .dag.store import Store

    wfs = [_load(w, root) for w in workflows]
    roots = {wf.root.resolve() for wf in wfs}
    if len(roots) != 1:
        _fail(f"the workflows write into different stores ({', '.join(map(str, sorted(roots)))}); gc one store at a time")
    store = Store(wfs[0].root)
    try:
        with run_lock(store.root):  # no run writes while the store is read and cleaned
            garbage = find_garbage(store, wfs)
            for g in garbage:
                typer.echo(f"{g.kind:8s} {g.bytes / 1e6:9.2f} MB  {g.path}")
            total = sum(g.bytes for g in garbage) / 1e6
            if not garbage:
                typer.echo(f"{store.root}: nothing to collect")
            elif yes:
                freed = remove_garbage(store, garbage) / 1e6
                typer.echo(f"removed {len(garbage)} entries, {freed:.1f} MB")
            else:
                typer.echo(f"{len(garbage)} entries, {total:.1f} MB; rerun with --yes to remove them")
    except RunError as exc:
        _fail(str(exc))


@data.command("stages")
def data_stages(
    modules: Annotated[list[str] | None, typer.Option(help="extra plugin module (repeatable)")] = None,
) -> None:
    """List the stage kinds with their inputs and every config key (type, default, meaning)."""
    from .dag.config import config_docs
    from .dag.workflow import import_stage_modules

    for name, kind in sorted(import_stage_modules(tuple(modules or ())).items()):
        typer.echo(f"[stages.{name}]  (code_version {kind.code_version}; inputs: {', '.join(kind.inputs) or 'none'})")
        for field, tp, default, doc in config_docs(kind.Config):
            typer.echo(f"  {field} = {default}    # {tp}: {doc}")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
