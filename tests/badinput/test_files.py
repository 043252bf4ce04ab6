"""Bad input at every file boundary, one case per row: workflow TOML, store manifests and names,
GarmentCode patterns and our own pattern artifacts, PLY / glTF meshes, BVH motion, shard files
and dataset indexes, checkpoints, scans and depth maps (command-line arguments: test_cli.py). Each row builds a real (tiny) bad file,
calls the loader a user's data goes through, and asserts the error type and that the message
names the file and what is wrong (the field, or what to pass). Store rows also assert that
nothing in the store changed."""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

from core.gltf import GltfError, read_glb
from core.meshio import MeshFileError, read_ply, write_ply
from core.shards import fileformat
from core.shards.index import DatasetIndexError, read_index
from model.body.bvh import read_bvh
from model.fit import FitInputError, load_depth, load_scan
from model.train.checkpoint import CheckpointError, load_model
from pipeline.dag import WorkflowError, load_workflow
from pipeline.dag.store import Store, StoreError
from pipeline.patterns.garmentcode import read_garmentcode
from pipeline.patterns.model import PatternError
from tests.pipeline.dag.conftest import toy_workflow

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 0 0 0
0 90 0 0 0 0 0 0 0
"""


def _write(path: Path, text: str | bytes) -> Path:
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    return path


# ---------------------------------------------------------------- workflow TOML

WORKFLOWS = {
    "stage name climbs out": ('[stages."../../escaped"]\nkind = "numbers"\ncount = 1\n', ["stages.../../escaped", "plain name"]),
    "stage name absolute": ('[stages."/tmp/x"]\nkind = "numbers"\ncount = 1\n', ["stages./tmp/x", "plain name"]),
    "stage name is the store's": ('[stages._tmp]\nkind = "numbers"\ncount = 1\n', ["stages._tmp", "not starting with '_'"]),
    "unknown key": ("[stages.numbers]\ncount = 1\ncuont = 2\n", ["stages.numbers", "cuont"]),
    "wrong type": ('[stages.numbers]\ncount = "three"\n', ["stages.numbers.count", "int"]),
    "negative timeout": ("[stages.numbers]\ncount = 1\ntimeout_s = -5\n", ["stages.numbers.timeout_s", "> 0"]),
    "fraction out of range": ("[stages.numbers]\ncount = 1\nmin_usable = 2\n", ["stages.numbers.min_usable", "fraction"]),
    "unknown kind": ('[stages.numbers]\nkind = "numberz"\ncount = 1\n', ["stages.numbers.kind", "numberz"]),
    "missing upstream": ('[stages.square]\ninputs = { numbers = "nums" }\n', ["stages.square.inputs.numbers", "nums"]),
}


@pytest.mark.parametrize("case", list(WORKFLOWS))
def test_workflow_files(tmp_path, case):
    body, words = WORKFLOWS[case]
    path = toy_workflow(tmp_path, body)
    with pytest.raises(WorkflowError) as info:
        load_workflow(path)
    msg = str(info.value)
    assert str(path) in msg and all(w in msg for w in words), msg


def test_workflow_toml_syntax_and_unknown_module(tmp_path):
    bad = _write(tmp_path / "bad.toml", '[run]\nname = "x"\nroot = "s"\n[stages.numbers\n')
    with pytest.raises(WorkflowError, match="bad.toml: not valid TOML"):
        load_workflow(bad)
    mod = _write(tmp_path / "mod.toml", '[run]\nname = "x"\nroot = "s"\nmodules = ["no_such_plugin"]\n'
                                        "[stages.numbers]\ncount = 1\n")
    with pytest.raises(WorkflowError) as info:
        load_workflow(mod)
    assert "mod.toml: run.modules" in str(info.value) and "no_such_plugin" in str(info.value)


# ---------------------------------------------------------------- the store: names that leave it

def _snapshot(root: Path) -> dict[str, str]:
    """Every file of the store (relative path -> sha256; symlinks by target)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _store_with_artifact(tmp_path: Path) -> tuple[Store, Path]:
    store = Store(tmp_path / "store")
    tmp = store.new_temp_dir("fields", "abc123")
    (tmp / "table.json").write_text("{}")
    store.commit("fields", "abc123", tmp, {"status": "ok", "sample_id": "s0"})
    outside = tmp_path / "secret.txt"
    outside.write_text("not the store's")
    return store, store.root / "fields" / "abc123"


def _edit_manifest(folder: Path, files: dict) -> None:
    m = json.loads((folder / "manifest.json").read_text())
    m["files"] = files
    (folder / "manifest.json").write_text(json.dumps(m))


STORE_CASES = {
    "manifest file climbs out": (lambda f, t: _edit_manifest(f, {"../../secret.txt": {}}), "load",
                                 ["manifest.json", "../../secret.txt", "leaves the artifact folder"]),
    "manifest file absolute": (lambda f, t: _edit_manifest(f, {"/etc/passwd": {}}), "load",
                               ["manifest.json", "/etc/passwd"]),
    "manifest not an object": (lambda f, t: (f / "manifest.json").write_text("[1, 2]"), "load",
                               ["manifest.json", "not a manifest"]),
    "symlink to outside": (lambda f, t: (f / "table.json").unlink() or os.symlink(t / "secret.txt", f / "table.json"),
                           "file", ["table.json", "outside its artifact folder", "--force fields"]),
    "stage name climbs out": (lambda f, t: None, "stage", ["../x", "plain name"]),
    "key climbs out": (lambda f, t: None, "key", ["../abc", "not a plain name"]),
}


@pytest.mark.parametrize("case", list(STORE_CASES))
def test_store_names_never_leave_it(tmp_path, case):
    damage, call, words = STORE_CASES[case]
    store, folder = _store_with_artifact(tmp_path)
    damage(folder, tmp_path)
    before = _snapshot(tmp_path)
    with pytest.raises(StoreError) as info:
        if call == "load":
            store.load("fields", "abc123")
        elif call == "file":
            store.load("fields", "abc123").file("table.json")
        elif call == "stage":
            store.load("../x", "abc123")
        else:
            store.load("fields", "../abc")
    msg = str(info.value)
    assert all(w in msg for w in words), msg
    assert _snapshot(tmp_path) == before  # nothing written, moved or removed


# ---------------------------------------------------------------- patterns

def test_garmentcode_files(tmp_path):
    bad_json = _write(tmp_path / "shirt_specification.json", '{"pattern": {"panels": ')
    with pytest.raises(PatternError) as info:
        read_garmentcode(bad_json)
    assert "shirt_specification.json" in str(info.value) and "not JSON" in str(info.value)
    no_panels = _write(tmp_path / "empty_specification.json", json.dumps({"pattern": {"panels": {}, "stitches": []}}))
    with pytest.raises(PatternError) as info:
        read_garmentcode(no_panels)
    assert "empty_specification.json" in str(info.value), str(info.value)
    template = _write(tmp_path / "tee_template.json", json.dumps({"pattern": {"panels": {"front": {"vertices": [[0, 0]],
                                                                                                   "edges": []}}}}))
    with pytest.raises(PatternError) as info:
        read_garmentcode(template)
    assert "tee_template.json" in str(info.value) and "front" in str(info.value), str(info.value)


def test_our_pattern_artifact_names_its_file(tmp_path):
    from pipeline.patterns.artifact import PATTERN, read_pattern

    store = Store(tmp_path / "store")
    tmp = store.new_temp_dir("patterns", "k0")
    (tmp / PATTERN).write_text(json.dumps({"name": "x", "panels": [{"name": "front", "vertices": [[0, 0]]}]}))
    art = store.commit("patterns", "k0", tmp, {"status": "ok", "sample_id": "x000"})
    with pytest.raises(PatternError) as info:
        read_pattern(art)
    assert PATTERN in str(info.value) and "front" in str(info.value), str(info.value)


# ---------------------------------------------------------------- meshes

MESHES = {
    "empty ply": (b"", MeshFileError, read_ply, ["not a PLY"]),
    "truncated binary ply": (b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nproperty float y\n"
                             b"property float z\nend_header\n" + b"\x00" * 20, MeshFileError, read_ply, ["truncated"]),
    "ply face out of range": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                              b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
                              b"3 0 1 7\n", MeshFileError, read_ply, ["face index is outside"]),
    "glb bad magic": (b"glTF" + b"\x00" * 4 + b"\x10\x00\x00\x00" + b"\x00" * 4, GltfError, read_glb, []),
    "glb not gltf": (b"PK\x03\x04 a zip file", GltfError, read_glb, []),
}


@pytest.mark.parametrize("case", list(MESHES))
def test_mesh_files(tmp_path, case):
    data, error, reader, words = MESHES[case]
    path = _write(tmp_path / ("m.glb" if reader is read_glb else "m.ply"), data)
    with pytest.raises(error) as info:
        reader(path)
    msg = str(info.value)
    assert str(path) in msg and all(w in msg for w in words), msg


# ---------------------------------------------------------------- BVH motion

BVHS = {
    "wrong channel count": (BVH.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 2 Zrotation Xrotation"),
                            ["motion frame 1 has 9 values"]),
    "unknown channel": (BVH.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), ["unknown channel", "Wrotation"]),
    "zero frames": (BVH.replace("Frames: 2", "Frames: 0"), ["no frames"]),
    "frame count disagrees": (BVH.replace("Frames: 2", "Frames: 3"), ["'Frames: 3'"]),
    "non-finite value": (BVH.replace("0 90 0 0 0 0 0 0 0\n0 90", "0 90 0 0 0 0 0 0 0\n0 nan"), ["finite"]),
    "no motion": (BVH.split("MOTION")[0], ["MOTION"]),
}


@pytest.mark.parametrize("case", list(BVHS))
def test_bvh_files(tmp_path, case):
    text, words = BVHS[case]
    path = _write(tmp_path / "clip.bvh", text)
    with pytest.raises(ValueError) as info:
        read_bvh(path)
    msg = str(info.value)
    assert "clip.bvh" in msg and all(w in msg for w in words), msg


def test_bvh_with_unknown_joints_cannot_be_retargeted(tmp_path):
    from model.body.retarget import load_bvh

    path = _write(tmp_path / "robot.bvh", BVH.replace("Hips", "Base").replace("Spine", "Arm"))
    with pytest.raises(ValueError) as info:
        load_bvh(path)
    assert "pelvis" in str(info.value) and "Base" in str(info.value), str(info.value)


# ---------------------------------------------------------------- shards and indexes

def _shard(tmp_path: Path) -> tuple[Path, bytes]:
    data = fileformat.encode({"points": np.zeros((4, 3), np.float32)}, {"kind": "pose"})
    return _write(tmp_path / "pose-000.nabc", data), data


SHARDS = {
    "truncated shard": (lambda p, d: (_write(p, d[:-7]), None, None), ["truncated"]),
    "bad checksum": (lambda p, d: (p, "0" * 64, None), ["sha256", "does not match the index"]),
    "size disagrees": (lambda p, d: (p, None, len(d) + 1), ["the index says"]),
    "garbage header": (lambda p, d: (_write(p, b"\xff" * 64), None, None), ["header"]),
}


@pytest.mark.parametrize("case", list(SHARDS))
def test_shard_files(tmp_path, case):
    path, data = _shard(tmp_path)
    make, words = SHARDS[case]
    path, sha, size = make(path, data)
    with pytest.raises(fileformat.ShardFileError) as info:
        fileformat.read(path, sha256=sha, size=size)
    msg = str(info.value)
    assert "pose-000.nabc" in msg and all(w in msg for w in words), msg


INDEXES = {
    "missing index": (None, ["index.json", "missing"]),
    "not json": ("{", ["index.json", "malformed"]),
    "other format": (json.dumps({"format": "webdataset"}), ["index.json", "webdataset"]),
    "future schema": (None, ["index.json", "schema version"]),
}


@pytest.mark.parametrize("case", list(INDEXES))
def test_dataset_indexes(tmp_path, case):
    from core.shards import schema

    text, words = INDEXES[case]
    if case == "future schema":
        text = json.dumps({"format": schema.FORMAT, "schema_version": 999})
    if text is not None:
        _write(tmp_path / "index.json", text)
    with pytest.raises(DatasetIndexError) as info:
        read_index(tmp_path)
    msg = str(info.value)
    assert all(w in msg for w in words), msg


# ---------------------------------------------------------------- checkpoints

@pytest.fixture(scope="module")
def saved_model(tmp_path_factory):
    from model.nets.model import FourSpaceModel
    from model.train.checkpoint import save_model
    from model.train.small import small_model_config

    folder = tmp_path_factory.mktemp("model")
    save_model(FourSpaceModel(small_model_config(), ["i0"], ["g0"]), folder)
    return folder


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


CHECKPOINTS = {
    "truncated weights": (lambda f: _write(f / "model.safetensors", (f / "model.safetensors").read_bytes()[:1000]),
                          ["model.safetensors", "corrupt"]),
    "missing weights": (lambda f: (f / "model.safetensors").unlink(), ["model.safetensors", "missing"]),
    "wrong config": (lambda f: _write(f / "model.json", (f / "model.json").read_text().replace('"hidden"', '"hiddn"', 1)),
                     ["model.json", "bad model config"]),
    "other file": (lambda f: _write(f / "model.json", json.dumps({"format": "something-else"})), ["model.json", "not a"]),
    "missing tensor": (lambda f: _drop_tensor(f), ["model.safetensors", "does not match model.json"]),
}


def _drop_tensor(folder: Path) -> None:
    from safetensors.torch import load_file, save_file

    tensors = load_file(str(folder / "model.safetensors"))
    tensors.pop(sorted(tensors)[0])
    save_file(tensors, str(folder / "model.safetensors"))


@pytest.mark.parametrize("case", list(CHECKPOINTS))
def test_checkpoints(saved_model, tmp_path, case):
    damage, words = CHECKPOINTS[case]
    folder = _copy(saved_model, tmp_path / "m")
    damage(folder)
    with pytest.raises(CheckpointError) as info:
        load_model(folder)
    msg = str(info.value)
    assert all(w in msg for w in words), msg


# ---------------------------------------------------------------- scans and depth maps for fitting

def test_scans_and_depth_maps(tmp_path):
    from PIL import Image

    np.save(tmp_path / "flat.npy", np.zeros((100, 2)))
    with pytest.raises(FitInputError, match=r"flat\.npy: expected an \(N, 3\)"):
        load_scan(tmp_path / "flat.npy")
    _write(tmp_path / "quad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(FitInputError, match=r"quad\.obj: line 4: face .* outside 1\.\.3"):
        load_scan(tmp_path / "quad.obj")
    _write(tmp_path / "cut.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n")  # trimesh's formats keep our message
    with pytest.raises(FitInputError, match=r"cut\.off: unreadable .*re-export it as binary PLY"):
        load_scan(tmp_path / "cut.off")
    _write(tmp_path / "cut.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\nendloop\n")
    with pytest.raises(FitInputError, match=r"cut\.stl: "):
        load_scan(tmp_path / "cut.stl")
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(tmp_path / "photo.png")
    with pytest.raises(FitInputError, match=r"photo\.png: 8-bit RGB PNG.*16-bit greyscale"):
        load_depth(tmp_path / "photo.png", intrinsics=(30, 30, 15, 10))
    Image.fromarray(np.full((20, 30), 1500, np.uint16)).save(tmp_path / "d.png")
    with pytest.raises(FitInputError, match=r"d\.png: intrinsics fx=-30.*positive"):
        load_depth(tmp_path / "d.png", intrinsics=(-30, 30, 15, 10))
    with pytest.raises(FitInputError, match=r"d\.png: intrinsics put the principal point outside"):
        load_depth(tmp_path / "d.png", intrinsics=(30, 30, 15, 45))
    tall = np.random.default_rng(0).normal(size=(500, 3)) * [0.002, 0.001, 0.004]  # a 1.6 cm "person": a scan in km?
    write_ply(tmp_path / "tiny.ply", tall, np.zeros((0, 3), np.int64))
    with pytest.raises(FitInputError, match=r"tiny\.ply: .*--units"):
        load_scan(tmp_path / "tiny.ply")


def test_a_missing_required_dependency_fails_the_test_run(monkeypatch):
    """Tests never skip what the project needs: a missing dependency stops the session, named."""
    import tests.conftest as root

    monkeypatch.setattr(root, "REQUIRED", root.REQUIRED + ("no_such_dependency_xyz",))
    with pytest.raises(pytest.UsageError, match="required dependencies missing: no_such_dependency_xyz"):
        root.pytest_sessionstart(None)


def test_a_flipped_non_manifold_scan_in_cm_y_up_reads_like_the_clean_one(tmp_path, body_model):
    """Real scans come inside out, with non-manifold edges and duplicated pieces, in centimetres
    with Y up: none of that is an error, and the reading does not depend on it."""
    v = body_model.mean_body().rest_vertices[0].detach().cpu().numpy().astype(np.float64)
    used, f = np.unique(np.asarray(body_model.shell_faces, np.int64), return_inverse=True)
    v, f = v[used], f.reshape(-1, 3)
    write_ply(tmp_path / "clean.ply", v, f)
    bad_f = np.concatenate([f[:, ::-1], f[:50, ::-1] + 0])  # every face flipped; 50 faces doubled: non-manifold
    yup_cm = np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1) * 100.0
    write_ply(tmp_path / "messy.ply", yup_cm, bad_f)
    clean, messy = load_scan(tmp_path / "clean.ply"), load_scan(tmp_path / "messy.ply")
    assert messy.report["units"]["value"] == "cm" and messy.report["up"]["value"] == "+y"
    # the same surface in our frame, up to the placement guess (it centres on random surface samples)
    d = messy.vertices - clean.vertices
    assert np.abs(d - d.mean(0)).max() < 1e-6 and np.abs(d).max() < 0.002
