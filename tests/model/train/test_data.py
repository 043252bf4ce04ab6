"""The data contract: validation messages, batching, npz folders."""
from __future__ import annotations

import numpy as np
import pytest

from model.train.data import DataError, MemoryData, check_sample, collate, load_npz_folder, save_npz_folder


def _identity(n=50, k=0):
    rng = np.random.default_rng(k)
    return {"object": np.int64(k), "points": rng.normal(size=(n, 3)).astype(np.float32),
            "sdf": rng.normal(size=n).astype(np.float32)}


def test_check_sample_names_key_and_shape():
    check_sample("identity", _identity())
    bad = _identity()
    bad["sdf"] = bad["sdf"][:10]
    with pytest.raises(DataError, match=r"identity\['sdf'\]: 10 points"):
        check_sample("identity", bad)
    with pytest.raises(DataError, match="lacks"):
        check_sample("clothing", _identity())
    with pytest.raises(DataError, match=r"shape \(50, 2\)"):
        check_sample("identity", {**_identity(), "points": np.zeros((50, 2))})


def test_sampler_batches_and_npz_round_trip(tmp_path):
    data = MemoryData(["a", "b"], ["g"], {"identity": [_identity(80, 0), _identity(120, 1)]})
    it = iter(data.stage("identity", points={"points": 32}))
    batch = collate([next(it) for _ in range(3)])
    assert batch["points"].shape == (3, 32, 3) and batch["object"].shape == (3,)
    assert data.stage("pose") is None
    save_npz_folder(data, str(tmp_path))
    again = load_npz_folder(str(tmp_path))
    assert again.identities == ["a", "b"] and len(again.records["identity"]) == 2
    assert np.array_equal(again.records["identity"][1]["sdf"], data.records["identity"][1]["sdf"])
    with pytest.raises(DataError, match="names.json"):
        load_npz_folder(str(tmp_path / "nothing"))
