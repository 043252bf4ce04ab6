"""Rigged exports: a real Anny body and a garment-like skinned mesh, posed at several named poses,
built in Blender, written as .glb / .fbx / .blend, then re-read with our own glTF reader and posed
with the file's own skin: every vertex within 1 mm of our LBS (measured: ~7 micrometres)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.blender.rig_data import Rig, RigError, SkinnedMesh

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def rig(body_model):
    """A real body (non-mean shape) and a 'garment': the body's torso vertices pushed 1 cm out along
    their normals with the body's weights (what canon's transfer gives a tight top), at three poses."""

    from core.mesh import vertex_normals
    from model.body.poses import named_pose
    from pipeline.bodies.build import build_body

    built = build_body(body_model, np.array([0.2, 0.6, 0.4, 0.7, 0.3, 0.5]), np.zeros(len(body_model.identity_labels)))
    normals = vertex_normals(built.vertices, built.faces)
    torso = np.flatnonzero((built.vertices[:, 2] > -0.25) & (built.vertices[:, 2] < 0.3))
    remap = np.full(len(built.vertices), -1)
    remap[torso] = np.arange(len(torso))
    faces = remap[built.faces]
    faces = faces[(faces >= 0).all(1)]
    garment = SkinnedMesh("garment", built.vertices[torso] + 0.01 * normals[torso], faces, built.skin_weights[torso])
    body = Rig.from_body(built.vertices, built.faces, built.skin_weights, built.joints)
    theta = np.stack([named_pose(p) for p in ("walk", "sit", "arms_up")])
    transl = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, -0.2], [0.3, 0.0, 0.05]])
    return dataclasses.replace(body.with_motion(theta, transl, ("walk", "sit", "arms_up")),
                               meshes=[*body.meshes, garment])


@pytest.fixture(scope="module")
def exported(rig, tmp_path_factory):
    from pipeline.blender.rigged import write_rigged

    out = tmp_path_factory.mktemp("rig")
    return write_rigged(rig, out, "rig", ("glb", "fbx", "blend"), picture=True, picture_size=96)


def test_glb_posed_by_its_own_skin_matches_our_lbs(rig, exported):
    from pipeline.blender.check import check_glb

    report = check_glb(exported["glb"], rig)
    assert report["ok"], report
    assert set(report["poses"]) == {"walk", "sit", "arms_up"}
    assert all(set(v) == {"body", "garment"} for v in report["poses"].values())
    assert report["max_error_m"] < 1e-4  # measured ~7e-6 (float32 files)


def test_the_check_fails_an_export_of_other_poses(rig, exported):
    from pipeline.blender.check import check_glb

    other = rig.with_motion(rig.theta[::-1].copy(), rig.transl[::-1].copy(), rig.pose_names)
    report = check_glb(exported["glb"], other)
    assert not report["ok"] and report["max_error_m"] > 0.05
    assert "misses our LBS" in report["reason"]
    renamed = dataclasses.replace(rig, meshes=[dataclasses.replace(rig.meshes[1], name="shirt"), rig.meshes[0]])
    report = check_glb(exported["glb"], renamed)
    assert not report["ok"] and "shirt" in report["reason"]


def test_exports_and_picture_are_written(exported):
    from PIL import Image

    assert exported["fbx"].read_bytes()[:18] == b"Kaydara FBX Binary"
    assert exported["blend"].stat().st_size > 100_000
    picture = np.asarray(Image.open(exported["png"]).convert("L"), np.float64)
    assert picture.shape == (96, 192)
    assert picture.std() > 10  # a figure, not a blank frame


def test_blender_deforms_like_our_lbs(rig, exported):
    """Blender's own evaluation of the saved scene agrees too (the .blend is the same rig)."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(exported["blend"]))
    posed = rig.posed()
    scene = bpy.context.scene
    for k in range(rig.n_poses):
        scene.frame_set(k + 1)
        graph = bpy.context.evaluated_depsgraph_get()
        for j, m in enumerate(rig.meshes):
            ev = bpy.data.objects[m.name].evaluated_get(graph)
            mesh = ev.to_mesh()
            co = np.empty(3 * len(mesh.vertices))
            mesh.vertices.foreach_get("co", co)
            ev.to_mesh_clear()
            assert np.abs(co.reshape(-1, 3) - posed[j][k]).max() < 1e-5


def test_rig_file_round_trip_and_validation(rig, tmp_path):
    rig.save(tmp_path / "rig.npz")
    back = Rig.load(tmp_path / "rig.npz")
    assert back.joint_names == rig.joint_names and back.pose_names == rig.pose_names
    assert np.array_equal(back.meshes[1].faces, rig.meshes[1].faces) and np.allclose(back.theta, rig.theta)
    bad = dataclasses.replace(rig.meshes[1], weights=rig.meshes[1].weights[:, :-1])
    with pytest.raises(RigError, match="mesh garment: weights"):
        dataclasses.replace(rig, meshes=[bad])
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(RigError, match="junk.npz: not a rig file"):
        Rig.load(tmp_path / "junk.npz")


def test_bones_point_at_their_children(rig):
    tails = rig.bone_tails()
    heads = rig.rest_joints
    spine = rig.joint_names.index("spine1")
    assert np.allclose(tails[0], heads[[j for j, p in enumerate(rig.parents) if p == 0]].mean(0))
    assert tails[spine][2] > heads[spine][2]  # the spine points up
    assert (np.linalg.norm(tails - heads, axis=1) >= 0.02 - 1e-12).all()


def test_isolated_samples_import_bpy_after_the_parent_did():
    """`import bpy` prepends Blender's script folders to sys.path; passed on to an isolated sample's
    PYTHONPATH they shadow the real bpy package (a rig sample failed with 'No module named _bpy')."""
    import os
    import subprocess
    import sys

    import bpy

    from pipeline.dag.execute import _inheritable_path

    assert any("scripts" in p for p in sys.path if "bpy" in p)  # what bpy does to its importer
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(_inheritable_path()))
    out = subprocess.run([sys.executable, "-c", "import bpy; print(bpy.app.version_string)"], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split()[-1] == bpy.app.version_string, out.stderr[-2000:]
