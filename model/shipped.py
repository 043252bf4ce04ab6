"""The checkpoint that ships with the project (checkpoints/open_model: model.safetensors,
model.json and MODEL_CARD.md; how it was made is in checkpoints/README.md), used by the commands
that are given no model folder, and by the Blender add-on when its Model field is empty.

`NABC_MODEL` (a model folder) takes its place, e.g. for a model of your own as the default.
"""
from __future__ import annotations

import os
from pathlib import Path

#: the shipped checkpoint's folder in a checkout of the project
SHIPPED = Path(__file__).resolve().parents[1] / "checkpoints" / "open_model"


def default_model_dir() -> Path:
    """The folder a command uses when it is given no model: $NABC_MODEL, else the shipped checkpoint.

    Raises FileNotFoundError, naming the folder and what to do, when it holds no model.
    """
    override = os.environ.get("NABC_MODEL")
    folder = Path(override) if override else SHIPPED
    missing = [name for name in ("model.json", "model.safetensors") if not (folder / name).is_file()]
    if missing:
        origin = "NABC_MODEL" if override else "the shipped checkpoint"
        raise FileNotFoundError(
            f"no model given, and {origin} at {folder} lacks {', '.join(missing)}: pass a model folder "
            "(model.safetensors + model.json, e.g. the demo's: `nabc data outputs workflows/demo.toml train`), "
            "or set NABC_MODEL to one")
    return folder
