"""Drape through the add-on: the project's whole drape pipeline on a coarse skirt (4 cm edges, one
pose), in the background of a headless Blender; the garment comes back skinned to the body's own
armature and poses with it as the independent glTF reader poses the drape's .glb."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.gltf import from_gltf_axes, read_glb
from core.gltf_pose import posed_meshes

from .blender_session import run_session

pytestmark = pytest.mark.blender

SHIFT = (1.0, -0.5, 0.0)
_SESSION = f'SHIFT = {SHIFT}\n' + '''
OUT["body"] = op("body_create")
arm = bpy.data.objects["body_armature"]
arm.location = SHIFT  # an artist moved the body: the garment must come back on it
PROPS.garment.program = "skirt"
OUT["garment"] = op("garment_create")
PROPS.drape.poses, PROPS.drape.edge_length = "walk", 0.04
OUT["drape"] = op("drape")
garment = bpy.data.objects.get("garment")
OUT["objects"] = sorted([o.name, o.type, o.parent.name if o.parent else None] for o in bpy.data.objects)
OUT["collections"] = sorted(c.name for c in bpy.data.collections)
if garment:
    OUT["modifiers"] = [[m.type, m.object.name if m.object else None] for m in garment.modifiers]
    OUT["groups"] = sorted(g.name for g in garment.vertex_groups)
    OUT["garment_collections"] = [c.name for c in garment.users_collection]
    OUT["action"] = [arm.animation_data.action.name, list(arm.animation_data.action.frame_range)]
    # the garment's evaluated vertices (world, our frame) at the rest frame and at the walk pose
    posed = {}
    for frame in (0, 1):
        SCENE.frame_set(frame)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = garment.evaluated_get(dg)
        mesh = ev.to_mesh()
        posed[frame] = [list(garment.matrix_world @ v.co) for v in mesh.vertices]
        ev.to_mesh_clear()
    OUT["posed"] = posed
    OUT["bones"] = sorted(b.name for b in arm.data.bones)
    # a rig whose bones are named otherwise cannot take the garment: the check says which bones
    import importlib
    other = arm.copy()
    other.data = arm.data.copy()
    other.data.bones["left_wrist"].name = "hand_l"
    try:
        importlib.import_module(ADDON + ".scene_io").garment_bone_check(garment, other)
    except Exception as exc:
        OUT["bone_mismatch"] = str(exc)
OUT["work_dirs"] = sorted(os.listdir(WORK))
import importlib
OUT["last_job"] = importlib.import_module(ADDON + ".command").LAST_JOB
'''


@pytest.mark.slow  # ~2 min (a full drape in Blender's process tree); the default run keeps under 15 min
def test_drape_comes_back_skinned_to_the_bodys_armature(addon_zip, tmp_path):
    out = run_session(tmp_path, addon_zip, _SESSION, timeout=590)
    assert out["body"]["ok"] and out["garment"]["ok"], (out["body"], out["garment"])
    assert out["drape"]["ok"], out["drape"]
    assert "draped and skinned to 'body_armature'" in out["drape"]["report"]
    # one body, one armature, one garment: the drape's own armature and body were deleted
    assert out["objects"] == [["body", "MESH", "body_armature"], ["body_armature", "ARMATURE", None],
                              ["garment", "MESH", "body_armature"]]
    assert out["collections"] == ["NABC Body"] and out["garment_collections"] == ["NABC Body"]
    assert out["modifiers"] == [["ARMATURE", "body_armature"]]
    assert set(out["groups"]) <= set(out["bones"])
    assert out["action"][1] == [0.0, 1.0]  # rest, then the walk pose
    # Blender's skinning of the re-parented garment against the drape's .glb posed by core.gltf
    work = [d for d in out["work_dirs"] if d.startswith("drape-")]
    g = read_glb(tmp_path / "work" / work[0] / "dressed.glb")
    fps = 24.0
    for frame in (0, 1):
        ref = next(m for m in posed_meshes(g, time=frame / fps) if m.name == "garment")
        ours = np.asarray(out["posed"][str(frame)])
        d, _ = cKDTree(from_gltf_axes(ref.posed) + SHIFT).query(ours)
        assert d.max() < 1e-3, (frame, d.max())
    rest, walk = (np.asarray(out["posed"][k]) for k in ("0", "1"))
    assert np.abs(walk - rest).max() > 0.01  # the walk moves the skirt (its hips turn, its legs swing)
    assert "skinned to bones ['left_wrist']" in out["bone_mismatch"], out.get("bone_mismatch")
    # progress came as the drape ran: one line per finished stage, the last one complete
    steps = out["last_job"]["progress"]
    assert len(steps) >= 3 and steps[-1][0] == steps[-1][1] and steps[-1][2] == "rig", steps
    assert "Traceback" not in out["stdout"] + out["stderr"]
