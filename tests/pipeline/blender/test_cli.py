"""`nabc blender ...`: the files the add-on imports, and the errors it shows."""
from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pipeline.cli import app

pytestmark = pytest.mark.blender
runner = CliRunner()


def _run(*args):
    return runner.invoke(app, ["blender", *map(str, args)])


def test_programs_and_poses_are_json():
    res = _run("programs")
    assert res.exit_code == 0, res.output
    programs = json.loads(res.stdout)
    assert {"tshirt", "skirt", "dress", "trousers"} <= set(programs)
    sleeve = programs["tshirt"]["sleeve_length"]
    assert sleeve["lo"] < sleeve["default"] < sleeve["hi"] and sleeve["doc"]
    assert "walk" in json.loads(_run("poses").stdout)


@pytest.fixture(scope="module")
def body_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("body")
    res = _run("body", out, "--height", 0.7, "--weight", 0.3, "--no-picture")
    assert res.exit_code == 0, res.output
    return out


def test_body_is_a_rigged_glb(body_dir):
    from core.gltf import read_glb
    from core.gltf_pose import posed_meshes
    from model.body import spaces

    params = json.loads((body_dir / "body.json").read_text())
    assert params["shape"]["height"] == 0.7 and params["measurements"]["height"] > 1.5
    (mesh,) = posed_meshes(read_glb(body_dir / "body.glb"))
    assert mesh.name == "body" and sorted(mesh.joint_names) == sorted(spaces.POSE_JOINTS)  # exporter order
    nodes = {n.get("name") for n in json.loads(_glb_json(body_dir / "body.glb"))["nodes"]}
    assert "body_armature" in nodes


def _glb_json(path) -> str:
    import struct

    raw = path.read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    return raw[20:20 + length].decode()


def test_garment_from_a_program_and_clear_errors(body_dir, tmp_path):
    res = _run("garment", tmp_path / "g", "--body", body_dir / "body.json", "--program", "skirt",
               "--design", '{"style": "aline"}')
    assert res.exit_code == 0, res.output
    info = json.loads((tmp_path / "g" / "garment.json").read_text())
    assert info["source"] == "program" and info["design"]["style"] == "aline"
    assert (tmp_path / "g" / "pattern.png").stat().st_size > 1000
    bad = tmp_path / "bad.json"
    bad.write_text('{"pattern": {"panels": {"front": {"vertices": [[0, 0]], "edges": []}}, "stitches": []}')
    res = _run("garment", tmp_path / "b", "--body", body_dir / "body.json", "--pattern", bad)
    assert res.exit_code == 2 and "bad.json" in res.stderr and "Traceback" not in res.output
    res = _run("garment", tmp_path / "b", "--body", body_dir / "body.json", "--program", "tshirt",
               "--design", '{"sleeve_length": 7}')
    assert res.exit_code == 2 and "tshirt.sleeve_length = 7 is outside" in res.stderr
    res = _run("garment", tmp_path / "b", "--body", body_dir / "body.json", "--program", "cape")
    assert res.exit_code == 2 and "unknown garment type 'cape'" in res.stderr


def test_dress_workflow_is_a_valid_one_sample_workflow(body_dir, tmp_path):
    from pipeline.blender.dress import DressError, workflow_text
    from pipeline.dag import load_workflow

    body = json.loads((body_dir / "body.json").read_text())
    garment = {"source": "program", "design": {"type": "tshirt", "sleeve_length": 0.3}}
    path = tmp_path / "wf.toml"
    path.write_text(workflow_text(tmp_path / "store", body, garment, ("walk", "sit"), 0.03))
    wf = load_workflow(path)
    assert wf.order == ("bodies", "patterns", "drape", "pose", "canon", "rig")
    assert wf.stages["pose"].config.poses == ("walk", "sit")
    assert wf.stages["bodies"].config.bodies[0].shape["height"] == 0.7
    with pytest.raises(DressError, match="'source' must be"):
        workflow_text(tmp_path, body, {"source": "shop"}, ("walk",), 0.03)
    res = _run("dress", tmp_path / "d", "--body", tmp_path / "missing.json", "--garment", tmp_path / "g.json")
    assert res.exit_code == 2 and "missing.json: cannot read the body" in res.stderr


def test_pose_named_and_errors(tmp_path):
    res = _run("pose", tmp_path, "--pose", "arms_up")
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "pose.json").read_text())
    assert len(data["frames"]) == 1 and len(data["frames"][0]["theta"]) == len(data["joint_names"])
    res = _run("pose", tmp_path, "--pose", "moonwalk")
    assert res.exit_code == 2 and "unknown pose name 'moonwalk'" in res.stderr
    res = _run("pose", tmp_path, "--pose", "walk", "--bvh", tmp_path / "x.bvh")
    assert res.exit_code == 2 and "exactly one of" in res.stderr


def test_animate_a_rig_with_named_poses(body_dir, tmp_path):
    res = _run("animate", body_dir / "rig.npz", tmp_path, "--pose", "sit", "--pose", "arms_up", "--formats", "glb")
    assert res.exit_code == 0, res.output
    check = json.loads((tmp_path / "check.json").read_text())
    assert check["ok"] and set(check["poses"]) == {"sit", "arms_up"} and check["max_error_m"] < 1e-4
    res = _run("animate", tmp_path / "nope.npz", tmp_path, "--pose", "sit")
    assert res.exit_code == 2 and "nope.npz: not a rig file" in res.stderr


def test_a_cmu_walk_poses_and_animates_a_rig(body_dir, tmp_path):
    from tests.bvh_files import walk, write_cmu

    clip = write_cmu(tmp_path / "walk.bvh", *walk(24))
    res = _run("pose", tmp_path / "p", "--bvh", clip, "--fps", 30, "--ground")
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "p" / "pose.json").read_text())
    assert data["fps"] == 30 and len(data["frames"]) == 6 and -0.9 < data["ground_z"] < -0.7  # 24 frames at 120 fps
    res = _run("animate", body_dir / "rig.npz", tmp_path / "a", "--bvh", clip, "--fps", 30, "--formats", "glb,fbx")
    assert res.exit_code == 0, res.output
    check = json.loads((tmp_path / "a" / "check.json").read_text())
    assert check["ok"] and len(check["poses"]) == 6
    assert (tmp_path / "a" / "animated.fbx").is_file()
    short = tmp_path / "short.bvh"
    short.write_text(clip.read_text().rstrip().rsplit(" ", 1)[0] + "\n")  # the last row loses a value
    res = _run("pose", tmp_path / "p", "--bvh", short)
    assert res.exit_code == 2 and "short.bvh" in res.stderr and "expected" in res.stderr
