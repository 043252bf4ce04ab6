"""The shipped workflow files load, validate and plan (no work runs)."""
from __future__ import annotations

from pathlib import Path

from pipeline.dag import RunOptions, load_workflow, run_workflow

WORKFLOWS = Path(__file__).resolve().parents[1] / "workflows"


def test_demo_plans_every_stage():
    wf = load_workflow(WORKFLOWS / "demo.toml")
    assert wf.order == ("bodies", "patterns", "drape", "pose", "canon", "rig", "fields", "shards", "train")


def test_dressup_dry_run_lists_task_counts(tmp_path):
    import dataclasses

    wf = load_workflow(WORKFLOWS / "dressup.toml")
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    report = run_workflow(wf, RunOptions(progress=False, dry_run=True))
    counts = {s: r["to_run"] for s, r in report["stages"].items()}
    assert counts == {"bodies": 60, "patterns": 600, "drape": 600, "pose": 600, "canon": 600, "fields": 660,
                      "shards": 1}
    assert not (tmp_path / "store").exists()


def test_gpu_small_plans_and_batches_its_drapes(tmp_path):
    import dataclasses

    wf = load_workflow(WORKFLOWS / "gpu_small.toml")
    assert wf.stages["drape"].config.batch_size == 16
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    report = run_workflow(wf, RunOptions(progress=False, dry_run=True))
    counts = {s: r["to_run"] for s, r in report["stages"].items()}
    assert counts == {"bodies": 4, "patterns": 16, "drape": 16, "pose": 16, "canon": 16, "fields": 20, "shards": 1}


def test_midgrid_holds_out_a_split_and_its_recipe_loads(tmp_path):
    """The shipped checkpoint's dataset (12 designs of each of the 9 types, a held-out split) and
    its training recipe (the paper-size networks) as `nabc model train --config` reads it."""
    import dataclasses
    from collections import Counter

    import numpy as np

    from core.config import build_config
    from model.nets.model import ModelConfig
    from model.train.config import TrainConfig
    from pipeline.model_cli import _config_data
    from pipeline.patterns import GARMENT_TYPES, sample_designs

    wf = load_workflow(WORKFLOWS / "midgrid.toml")
    patterns = wf.stages["patterns"].config
    types = Counter(d.garment_type for d in sample_designs(patterns.design_block(), np.random.default_rng(0)))
    assert set(types) == set(GARMENT_TYPES) and set(types.values()) == {12}
    assert wf.stages["shards"].config.held_out.poses > 0 and wf.stages["shards"].config.held_out.identities > 0
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    counts = {s: r["to_run"] for s, r in run_workflow(wf, RunOptions(progress=False, dry_run=True))["stages"].items()}
    assert counts == {"bodies": 24, "patterns": 216, "drape": 216, "pose": 216, "canon": 216, "fields": 240, "shards": 1}
    recipe = build_config(TrainConfig, _config_data(WORKFLOWS / "midgrid_train.toml"))
    assert recipe.model == ModelConfig() and recipe.clothing.steps > recipe.identity.steps


def test_open_model_recipe_plans_every_type_and_trains_the_paper_size_networks(tmp_path):
    """The shipped checkpoint's dataset (checkpoints/recipe.sh): 3 designs of each of the 9 types
    on 1 body each, a held-out split, fields off the GPU worker; its training config the
    paper-size networks with a relu clothing UDF."""
    import dataclasses
    from collections import Counter

    import numpy as np

    from core.config import build_config
    from model.nets.model import ModelConfig
    from model.train.config import TrainConfig
    from pipeline.model_cli import _config_data
    from pipeline.patterns import GARMENT_TYPES, sample_designs

    wf = load_workflow(WORKFLOWS / "open_model.toml")
    types = Counter(d.garment_type for d in sample_designs(wf.stages["patterns"].config.design_block(),
                                                           np.random.default_rng(0)))
    assert set(types) == set(GARMENT_TYPES) and set(types.values()) == {3}
    held = wf.stages["shards"].config.held_out
    assert held.identities > 0 and held.designs > 0 and not wf.stages["fields"].config.gpu
    wf = dataclasses.replace(wf, run=dataclasses.replace(wf.run, root=str(tmp_path / "store"), device="cpu"))
    counts = {s: r["to_run"] for s, r in run_workflow(wf, RunOptions(progress=False, dry_run=True))["stages"].items()}
    assert counts == {"bodies": 12, "patterns": 27, "drape": 27, "pose": 27, "canon": 27, "fields": 39, "shards": 1}
    recipe = build_config(TrainConfig, _config_data(WORKFLOWS / "open_model_train.toml"))
    paper = ModelConfig()
    assert recipe.model.identity == paper.identity and recipe.model.clothing.hidden == paper.clothing.hidden
    assert recipe.model.clothing.activation == "relu" and recipe.compile == "off"


def test_the_demo_held_out_set_differs_from_the_demo_by_its_seed_alone():
    """workflows/demo_heldout.toml: the demo's records up to canon, under another seed (new
    identities and shapes for the same designs and pose)."""
    import dataclasses

    demo, held = load_workflow(WORKFLOWS / "demo.toml"), load_workflow(WORKFLOWS / "demo_heldout.toml")
    assert held.order == ("bodies", "patterns", "drape", "pose", "canon")
    assert held.run.seed != demo.run.seed and held.run.root != demo.run.root
    for stage in held.order:
        assert dataclasses.asdict(held.stages[stage]) == dataclasses.asdict(demo.stages[stage]), stage
