"""Keys, rng streams, config coercion and the store's commit protocol (no dask)."""
from __future__ import annotations

import dataclasses
import json
from typing import Literal, Optional

import numpy as np
import pytest

from pipeline.dag.config import WorkflowError, build_config, doc_field
from pipeline.dag.keys import canonical_json, content_key, rng_for
from pipeline.dag.store import MANIFEST, Store


def test_content_key_ignores_dict_order_and_sees_every_value():
    a = {"stage": "s", "config": {"x": 1, "y": [1, 2]}, "seed": 0}
    b = {"seed": 0, "config": {"y": [1, 2], "x": 1}, "stage": "s"}
    assert content_key(a) == content_key(b)
    assert content_key(a) != content_key({**a, "seed": 1})
    assert content_key(a) != content_key({**a, "config": {"x": 1.5, "y": [1, 2]}})
    with pytest.raises(ValueError):
        canonical_json({"x": float("nan")})


def test_rng_streams_are_stable_and_independent():
    x = rng_for(0, "bodies", "b001").random(4)
    assert np.array_equal(x, rng_for(0, "bodies", "b001").random(4))
    assert not np.array_equal(x, rng_for(0, "bodies", "b002").random(4))
    assert not np.array_equal(x, rng_for(1, "bodies", "b001").random(4))
    assert not np.array_equal(x, rng_for(0, "patterns", "b001").random(4))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Inner:
    sigma: float = doc_field("noise", 0.01)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Outer:
    mode: Literal["a", "b"] = doc_field("mode", "a")
    limit: Optional[int] = doc_field("optional limit", None)
    pair: tuple[float, float] = doc_field("a range", (0.0, 1.0))
    inner: Inner = doc_field("nested", default_factory=Inner)


def test_config_coercion():
    cfg = build_config(Outer, {"mode": "b", "limit": 3, "pair": [0, 2.5], "inner": {"sigma": 1}}, "f.toml: stages.x")
    assert cfg == Outer(mode="b", limit=3, pair=(0.0, 2.5), inner=Inner(sigma=1.0))
    with pytest.raises(WorkflowError, match=r"stages.x.mode: expected one of 'a', 'b'"):
        build_config(Outer, {"mode": "c"}, "f.toml: stages.x")
    with pytest.raises(WorkflowError, match=r"stages.x.pair: expected a list of 2 values"):
        build_config(Outer, {"pair": [1, 2, 3]}, "f.toml: stages.x")
    with pytest.raises(WorkflowError, match=r"stages.x.inner: unknown key\(s\) sgima"):
        build_config(Outer, {"inner": {"sgima": 1}}, "f.toml: stages.x")
    with pytest.raises(WorkflowError, match=r"stages.x.limit: expected integer"):
        build_config(Outer, {"limit": True}, "f.toml: stages.x")


def test_commit_writes_manifest_last_and_replaces_atomically(tmp_path):
    store = Store(tmp_path)
    tmp = store.new_temp_dir("s", "k1")
    (tmp / "a.bin").write_bytes(b"abc")
    assert store.load("s", "k1") is None  # a temp folder is never an artifact
    art = store.commit("s", "k1", tmp, {"status": "ok", "sample_id": "x"})
    assert art.ok and store.load("s", "k1").manifest["files"]["a.bin"]["size"] == 3
    assert not tmp.exists()
    # a duplicate task's commit keeps the first copy; a replacing commit swaps it
    dup = store.new_temp_dir("s", "k1")
    (dup / "a.bin").write_bytes(b"zzz")
    store.commit("s", "k1", dup, {"status": "ok", "sample_id": "x"})
    assert (art.path / "a.bin").read_bytes() == b"abc"
    new = store.new_temp_dir("s", "k1")
    (new / "a.bin").write_bytes(b"new")
    store.commit("s", "k1", new, {"status": "ok", "sample_id": "x"}, replace=True)
    assert (art.path / "a.bin").read_bytes() == b"new"
    # a folder without its manifest (damaged by hand) is not complete
    (art.path / MANIFEST).unlink()
    assert store.load("s", "k1") is None
    bad = store.new_temp_dir("s", "k2")
    (bad / MANIFEST).write_text("{}")
    with pytest.raises(RuntimeError, match="manifest.json"):
        store.commit("s", "k2", bad, {"status": "ok"})
    assert json.loads(json.dumps(art.manifest))  # manifests are plain JSON
