"""Checkpoints: safetensors tensors + JSON data, written atomically, never pickles.

Layout of a training directory ``out/``:

    out/train_config.json                 TrainConfig (core.config JSON)
    out/model.safetensors, out/model.json the latest model (weights + codes; config and names)
    out/checkpoints/latest.json           {"name": "<checkpoint dir>"}  (written last)
    out/checkpoints/<stage>-<step>/
        model.safetensors                 every state_dict tensor, latent codes included
        model.json                        {"format", "config": ModelConfig, "identities", "garments"}
        optimizer.safetensors             Adam moments ("state.<param>.<name>")
        state.json                        stage, step, completed stages, history, sha256 per file

A checkpoint directory is written under a temporary name and renamed into place, then
latest.json is replaced; a crash leaves the previous checkpoint intact. Every load checks
the recorded sha256s, and any unreadable or corrupt file raises ``CheckpointError`` naming it.
"""
from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import torch

from core.config import build_config, config_to_data
from core.failpoints import failpoint
from core.files import file_sha256, temp_path, write_json_atomic
from model.nets.model import FourSpaceModel, ModelConfig

FORMAT = "neural-abc-four-space/1"


class CheckpointError(RuntimeError):
    """A checkpoint or model file is missing, unreadable or corrupt (the message names it)."""


def _save_tensors(tensors: dict[str, torch.Tensor], path: Path, metadata: dict[str, str] | None = None) -> None:
    from safetensors.torch import save_file

    tmp = temp_path(path)
    save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(tmp), metadata=metadata)
    os.replace(tmp, path)


def _load_tensors(path: Path, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file

    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return load_file(str(path), device=str(device))
    except Exception as exc:  # safetensors raises its own error type for bad headers/data
        raise CheckpointError(f"{path}: corrupt or unreadable safetensors file ({exc})") from None


def _load_json(path: Path) -> Any:
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{path}: corrupt JSON ({exc})") from None


# --- models ----------------------------------------------------------------------------------
def save_model(model: FourSpaceModel, folder: str | Path, dtype: torch.dtype | None = None) -> Path:
    """Write model.safetensors and model.json into folder; returns folder. dtype: store the
    floating-point tensors in this type (e.g. torch.bfloat16 for a shipped model at half the
    size; `load_model` reads them back into float32 networks)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tensors = model.state_dict()
    if dtype is not None:
        tensors = {k: v.to(dtype) if v.is_floating_point() else v for k, v in tensors.items()}
    _save_tensors(tensors, folder / "model.safetensors", {"format": FORMAT})
    write_json_atomic(folder / "model.json", {"format": FORMAT, "config": config_to_data(model.cfg),
                                       "identities": model.identity_codes.names,
                                       "garments": model.garment_codes.names})
    return folder


def load_model(folder: str | Path, device: str | torch.device = "cpu") -> FourSpaceModel:
    """A FourSpaceModel from a folder holding model.safetensors + model.json (eval mode)."""
    folder = Path(folder)
    meta = _load_json(folder / "model.json")
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"{folder / 'model.json'}: not a {FORMAT} model description")
    try:
        cfg = build_config(ModelConfig, meta["config"])
    except (KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{folder / 'model.json'}: bad model config ({exc})") from None
    model = FourSpaceModel(cfg, meta["identities"], meta["garments"])
    tensors = _load_tensors(folder / "model.safetensors")
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{folder / 'model.safetensors'}: does not match model.json ({exc})") from None
    return model.to(device).eval()


# --- optimisers ------------------------------------------------------------------------------
def optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """An optimiser's state as flat tensors + JSON data (param groups, non-tensor state)."""
    sd = opt.state_dict()
    tensors, plain = {}, {}
    for pid, st in sd["state"].items():
        for name, value in st.items():
            if torch.is_tensor(value):
                tensors[f"state.{pid}.{name}"] = value
            else:
                plain[f"{pid}.{name}"] = value
    return tensors, {"param_groups": sd["param_groups"], "plain": plain}


def optimizer_state(tensors: dict[str, torch.Tensor], data: dict[str, Any]) -> dict[str, Any]:
    """Inverse of optimizer_tensors: a state_dict for ``Optimizer.load_state_dict``."""
    state: dict[int, dict[str, Any]] = {}
    for key, value in tensors.items():
        _, pid, name = key.split(".", 2)
        state.setdefault(int(pid), {})[name] = value
    for key, value in data["plain"].items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value
    return {"state": state, "param_groups": data["param_groups"]}


# --- training checkpoints --------------------------------------------------------------------
def save_checkpoint(out_dir: str | Path, model: FourSpaceModel, opt: torch.optim.Optimizer | None,
                    state: dict[str, Any], keep: int = 2) -> Path:
    """Write a checkpoint (see module docstring) and point latest.json at it; keep the newest
    ``keep`` checkpoints. state: JSON data (stage, step, completed, history, ...)."""
    root = Path(out_dir) / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    name = f"{state['stage']}-{state['step']:07d}"
    tmp = root / f".tmp-{uuid.uuid4().hex[:8]}"
    save_model(model, tmp)
    state = dict(state)
    if opt is not None:
        tensors, data = optimizer_tensors(opt)
        _save_tensors(tensors, tmp / "optimizer.safetensors")
        state["optimizer"] = data
    state["files"] = {p.name: file_sha256(p) for p in sorted(tmp.iterdir())}
    write_json_atomic(tmp / "state.json", state, allow_nan=True)  # a diverged loss stays NaN
    final = root / name
    failpoint("checkpoint.replace")  # fault-injection tests die here: a complete temp folder, no checkpoint yet
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    write_json_atomic(root / "latest.json", {"name": name})
    done = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
                  key=lambda p: p.stat().st_mtime)
    for old in done[:-keep] if keep > 0 else []:
        if old.name != name:
            shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """The folder latest.json points at, or None when there is no checkpoint yet."""
    pointer = Path(out_dir) / "checkpoints" / "latest.json"
    if not pointer.exists():
        return None
    data = _load_json(pointer)
    folder = pointer.parent / str(data.get("name", ""))
    if not folder.is_dir():
        raise CheckpointError(f"{pointer}: points at missing checkpoint {folder}")
    return folder


def load_checkpoint(folder: str | Path, device: str | torch.device = "cpu"
                    ) -> tuple[FourSpaceModel, dict[str, Any], dict[str, Any] | None]:
    """(model, state, optimizer state_dict or None) of a checkpoint folder, checksums verified."""
    folder = Path(folder)
    state = _load_json(folder / "state.json")
    for fname, digest in state.get("files", {}).items():
        path = folder / fname
        if not path.is_file():
            raise CheckpointError(f"{path}: missing")
        if file_sha256(path) != digest:
            raise CheckpointError(f"{path}: corrupt (sha256 differs from {folder / 'state.json'})")
    model = load_model(folder, device)
    opt = None
    if (folder / "optimizer.safetensors").is_file() and "optimizer" in state:
        opt = optimizer_state(_load_tensors(folder / "optimizer.safetensors", device), state["optimizer"])
    return model, state, opt
