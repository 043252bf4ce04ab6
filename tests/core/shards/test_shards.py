"""Shards: write / verify / read round trip, schema validation on write, corrupt and truncated
shards named by verify and refused by the reader, value checks, safetensors compatibility."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from core.files import write_bytes_atomic
from core.shards import (DatasetWriter, Record, SchemaError, ShardConfig, ShardFileError, read_index, verify_dataset,
                         write_dataset)
from core.shards.fileformat import encode

PARAMS = {"clothing_udf": {"clip": 0.1}, "pose": {"clip": 0.1}}


def udf_record(i: int, rng: np.random.Generator, n: int | None = None) -> Record:
    n = int(rng.integers(20, 60)) if n is None else n
    g = rng.normal(size=(n, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    arrays = {"points": rng.normal(size=(n, 3)).astype(np.float32),
              "udf": rng.uniform(0, 0.1, n).astype(np.float32), "gradient": g.astype(np.float32),
              "group": rng.integers(0, 4, n).astype(np.uint8)}
    return Record(arrays=arrays, sample_id=f"g{i % 4}__b{i}", labels={"garment": f"g{i % 4}", "identity": f"b{i}"})


def skin_record(i: int, rng: np.random.Generator) -> Record:
    w = rng.uniform(0, 1, (30, 20))
    w /= w.sum(1, keepdims=True)
    return Record(arrays={"points": rng.normal(size=(30, 3)).astype(np.float32), "weights": w.astype(np.float32),
                          "group": np.zeros(30, np.uint8)}, sample_id=f"b{i}", labels={"identity": f"b{i}",
                                                                                      "shape": f"s{i % 2}"})


def pose_record(i: int, rng: np.random.Generator) -> Record:
    q = rng.normal(size=(15, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    arrays = {"canonical": rng.normal(size=(25, 3)).astype(np.float32), "posed": rng.normal(size=(25, 3)).astype(np.float32),
              "mean": rng.normal(size=(25, 3)).astype(np.float32),
              "unposed": rng.normal(size=(25, 3)).astype(np.float32), "part": (np.arange(25) % 2).astype(np.uint8), "query": rng.normal(size=(15, 3)).astype(np.float32),
              "query_udf": rng.uniform(0, 0.1, 15).astype(np.float32), "query_gradient": q.astype(np.float32),
              "query_group": np.zeros(15, np.uint8), "theta": rng.normal(size=(20, 3)).astype(np.float32),
              "beta_s": rng.uniform(0, 1, 6).astype(np.float32),
              "rest_joints": rng.normal(size=(20, 3)).astype(np.float32)}
    return Record(arrays=arrays, sample_id=f"p{i}", labels={"pose": f"walk{i % 3}", "garment": "g0",
                                                            "identity": f"b{i}", "shape": "s0"})


@pytest.fixture()
def dataset(tmp_path):
    rng = np.random.default_rng(0)
    items = [("clothing_udf", udf_record(i, rng)) for i in range(10)]
    items += [("skinning", skin_record(i, rng)) for i in range(5)] + [("pose", pose_record(i, rng)) for i in range(4)]
    index = write_dataset(tmp_path / "ds", items, ShardConfig(max_records=3), PARAMS)
    return tmp_path / "ds", items, index


def test_round_trip(dataset):
    from core.shards import ShardDataset

    root, items, index = dataset
    assert verify_dataset(root).ok, verify_dataset(root).summary()
    assert [k.records for k in index.kinds.values()] == [10, 5, 4]
    assert len(index.kinds["clothing_udf"].shards) == 4  # 3 + 3 + 3 + 1
    assert index.vocabulary["garment"] == ["g0", "g1", "g2", "g3"]
    by_id = {r.sample_id: (k, r) for k, r in items}
    for kind in ("clothing_udf", "skinning", "pose"):
        got = list(ShardDataset(root, kind, shuffle=False))
        assert len(got) == index.kinds[kind].records
        for item in got:
            k, rec = by_id[item["sample_id"]]
            assert k == kind
            for name, a in rec.arrays.items():
                np.testing.assert_array_equal(item[name].numpy(), a)
            for label, value in rec.labels.items():
                assert index.label_name(label, item[label]) == value
    assert not list(root.rglob("*.tmp"))  # atomic writes leave no temporaries


def test_safetensors_can_read_a_shard(dataset):
    import safetensors.numpy as st
    root, _, index = dataset
    tensors = st.load_file(str(root / index.kinds["pose"].shards[0].file))
    assert tensors["theta"].shape == (3, 20, 3) and tensors["_offsets/queries"].tolist() == [0, 15, 30, 45]


def test_writer_refuses_bad_records(tmp_path):
    rng = np.random.default_rng(1)
    w = DatasetWriter(tmp_path / "x", params=PARAMS)
    rec = udf_record(0, rng)
    cases = [("udf", rec.arrays["udf"].astype(np.float64), "dtype"),
             ("udf", np.full_like(rec.arrays["udf"], 0.5), "clip"),
             ("gradient", rec.arrays["gradient"] * 2, "unit"),
             ("points", np.where(np.arange(len(rec.arrays["points"]))[:, None] == 3, np.nan,
                                 rec.arrays["points"]).astype(np.float32), "non-finite"),
             ("group", rec.arrays["group"][:-1], "rows")]
    for field, value, words in cases:
        bad = Record(arrays={**rec.arrays, field: value}, sample_id="bad7", labels=rec.labels)
        with pytest.raises(SchemaError, match=f"bad7.*{words}"):
            w.add("clothing_udf", bad)
    with pytest.raises(SchemaError, match="needs parameters"):
        DatasetWriter(tmp_path / "y").add("clothing_udf", rec)
    with pytest.raises(SchemaError, match="unknown record kind"):
        w.add("nope", rec)
    w.close()
    with pytest.raises(FileExistsError):
        DatasetWriter(tmp_path / "x")


def _corrupt(path, how):
    data = bytearray(path.read_bytes())
    if how == "flip":
        data[-5] ^= 0xFF
    elif how == "truncate":
        data = data[: len(data) // 2]
    elif how == "header":
        data[10:14] = b"\x00\xff\x00\xff"
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("how, words, unchecked", [("flip", "sha256", None), ("truncate", "bytes", "bytes"),
                                                   ("header", "sha256", "header")])
def test_corrupt_shard_is_named_and_refused(dataset, how, words, unchecked):
    from core.shards import ShardDataset

    root, _, index = dataset
    bad = index.kinds["clothing_udf"].shards[2].file
    _corrupt(root / bad, how)
    report = verify_dataset(root)
    assert not report.ok and report.bad_shards == [bad], report.summary()
    assert any(p.shard == bad and re.search(words, p.what) for p in report.problems)
    with pytest.raises(ShardFileError, match=bad.replace("/", ".")):
        list(ShardDataset(root, "clothing_udf", shuffle=False))
    # without the checksum, the size and header checks still refuse a truncated or garbled shard
    if unchecked:
        with pytest.raises(ShardFileError, match=unchecked):
            list(ShardDataset(root, "clothing_udf", shuffle=False, verify_sha=False))


def test_verify_checks_values_and_index(dataset):
    """A shard whose bytes match the index but whose values break the rules (written by another
    tool) is named with the field and the problem."""
    root, _, index = dataset
    entry = index.kinds["skinning"].shards[0]
    from core.shards.fileformat import read

    arrays, meta = read(root / entry.file)
    arrays = {k: np.array(v) for k, v in arrays.items()}
    arrays["weights"][0, 0] += 0.5
    data = encode(arrays, meta)
    digest = write_bytes_atomic(root / entry.file, data)
    raw = json.loads((root / "index.json").read_text())
    shard = raw["kinds"]["skinning"]["shards"][0]
    shard["sha256"], shard["bytes"] = digest, len(data)
    (root / "index.json").write_text(json.dumps(raw))
    report = verify_dataset(root)
    assert report.bad_shards == [entry.file] and "partition of unity" in report.problems[0].what
    (root / "index.json").write_text("{not json")
    report = verify_dataset(root)
    assert not report.ok and report.problems[0].shard == "index.json"


def test_unfinished_dataset_has_no_index(tmp_path):
    w = DatasetWriter(tmp_path / "z", ShardConfig(max_records=1), params=PARAMS)
    rng = np.random.default_rng(2)
    w.add("clothing_udf", udf_record(0, rng))
    w.add("clothing_udf", udf_record(1, rng))  # the first shard is written now
    assert list((tmp_path / "z").rglob("*.safetensors"))
    report = verify_dataset(tmp_path / "z")
    assert not report.ok and "missing" in report.problems[0].what
    w.close()
    assert read_index(tmp_path / "z").kinds["clothing_udf"].records == 2


def test_shard_size_limit_by_bytes(tmp_path):
    rng = np.random.default_rng(3)
    items = [("clothing_udf", udf_record(i, rng, n=100)) for i in range(6)]
    one = sum(a.nbytes for a in items[0][1].arrays.values())
    index = write_dataset(tmp_path / "b", items, ShardConfig(max_bytes=2 * one + 1), PARAMS)
    assert [s.records for s in index.kinds["clothing_udf"].shards] == [2, 2, 2]


def test_nabc_data_verify_command(dataset):
    from typer.testing import CliRunner

    from pipeline.cli import app

    root, _, index = dataset
    result = CliRunner().invoke(app, ["data", "verify", str(root)])
    assert result.exit_code == 0 and "OK" in result.output, result.output
    shard = sorted(root.glob("*.safetensors"))[0] if list(root.glob("*.safetensors")) else \
        sorted(p for p in root.rglob("*") if p.is_file() and p.name != "index.json")[0]
    data = bytearray(shard.read_bytes())
    data[-5] ^= 0xFF
    shard.write_bytes(bytes(data))
    result = CliRunner().invoke(app, ["data", "verify", str(root)])
    assert result.exit_code == 1 and shard.name in result.output, result.output


def test_a_verified_shard_is_hashed_once_per_process_until_it_changes(dataset, monkeypatch):
    """Reading a shard again (every training epoch) skips the sha256 of an unchanged file; an
    edit in place (new mtime) or a rewrite is hashed again and a corruption is still refused."""
    import hashlib
    import os

    from core.shards import fileformat

    root, _, index = dataset
    entry = index.kinds["clothing_udf"].shards[0]
    path = root / entry.file
    old = path.stat().st_mtime_ns - 10 * 10**9
    os.utime(path, ns=(old, old))  # settled: written over a second ago
    calls = []
    real = hashlib.sha256
    monkeypatch.setattr(fileformat.hashlib, "sha256", lambda data: calls.append(1) or real(data))
    for _ in range(3):
        fileformat.read(path, sha256=entry.sha256, size=entry.bytes)
    assert len(calls) == 1
    _corrupt(path, "flip")  # same size, new mtime
    os.utime(path, ns=(old - 10**9, old - 10**9))  # still an old one, but not the one hashed
    with pytest.raises(ShardFileError, match="sha256"):
        fileformat.read(path, sha256=entry.sha256, size=entry.bytes)
    # a fresh file (mtime within the last second) is not remembered: hashed on every read
    fresh = root / "fresh.bin"
    fresh.write_bytes((root / index.kinds["clothing_udf"].shards[1].file).read_bytes())
    e1 = index.kinds["clothing_udf"].shards[1]
    calls.clear()
    for _ in range(2):
        fileformat.read(fresh, sha256=e1.sha256, size=e1.bytes)
    assert len(calls) == 2


def test_keep_skips_records_before_reading_their_arrays(dataset, monkeypatch):
    from core.shards import ShardDataset

    root, _, _ = dataset
    everything = list(ShardDataset(root, "clothing_udf", shuffle=False))
    codes = sorted({int(it["identity"]) for it in everything})
    assert len(codes) > 1
    reads = []
    real = ShardDataset._item
    monkeypatch.setattr(ShardDataset, "_item", lambda self, *a: reads.append(1) or real(self, *a))
    kept = list(ShardDataset(root, "clothing_udf", shuffle=False, keep=lambda labels: labels["identity"] != codes[0]))
    assert kept and all(int(it["identity"]) != codes[0] for it in kept)
    assert len(kept) == sum(int(it["identity"]) != codes[0] for it in everything)
    assert len(reads) == len(kept)  # the refused records were never gathered
