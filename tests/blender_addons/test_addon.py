"""The add-on's operators against the real project, in one headless Blender session (a body takes
~12 s to build, so the sections share it): body, garment from a program and from a pattern file,
a named pose, a BVH clip, .glb / .fbx export, and the meshes of a tiny model trained for the tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core.gltf import read_glb
from core.gltf_pose import posed_meshes

from .blender_session import run_session

pytestmark = pytest.mark.blender

# A 20-joint CMU-named skeleton (Y up, cm, T-pose rest): (name, parent, offset, end site or None).
_SKELETON = [
    ("Hips", None, (0, 0, 0), None), ("LowerBack", "Hips", (0, 5, 0), None),
    ("Spine", "LowerBack", (0, 10, 0), None), ("Spine1", "Spine", (0, 10, 0), None),
    ("Neck", "Spine1", (0, 20, 0), None), ("Head", "Neck", (0, 10, 0), (0, 15, 0)),
    *[j for s, x in (("Left", 1), ("Right", -1)) for j in (
        (f"{s}Shoulder", "Spine1", (3 * x, 17, 0), None), (f"{s}Arm", f"{s}Shoulder", (15 * x, 0, 0), None),
        (f"{s}ForeArm", f"{s}Arm", (28 * x, 0, 0), None), (f"{s}Hand", f"{s}ForeArm", (25 * x, 0, 0), (10 * x, 0, 0)))],
    *[j for s, x in (("Left", 1), ("Right", -1)) for j in (
        (f"{s}UpLeg", "Hips", (9 * x, -5, 0), None), (f"{s}Leg", f"{s}UpLeg", (0, -42, 0), None),
        (f"{s}Foot", f"{s}Leg", (0, -42, 0), (0, -5, 12)))],
]
_ROTATION = "Zrotation Xrotation Yrotation"


def _hierarchy(name: str, depth: int = 0) -> list[str]:
    """The BVH block of joint `name` and its children (depth-first, the file's channel order)."""
    _, parent, offset, end = next(j for j in _SKELETON if j[0] == name)
    pad = "  " * depth
    channels = f"6 Xposition Yposition Zposition {_ROTATION}" if parent is None else f"3 {_ROTATION}"
    lines = [f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}", f"{pad}{{",
             f"{pad}  OFFSET {' '.join(map(str, offset))}", f"{pad}  CHANNELS {channels}"]
    for child in (j[0] for j in _SKELETON if j[1] == name):
        lines += _hierarchy(child, depth + 1)
    if end is not None:
        lines += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(map(str, end))}", f"{pad}  }}"]
    return lines + [f"{pad}}}"]


def write_bvh(path: Path) -> Path:
    """3 frames at 30 fps: rest; the left knee bent 60 deg; the hips 10 units sideways, the left arm down 45 deg."""
    lines = _hierarchy("Hips")
    order = [line.split()[1] for line in lines if line.split()[0] in ("ROOT", "JOINT")]

    def col(joint: str, axis: str) -> int:  # rotation channels come in Z, X, Y order; the root's after 3 positions
        return (3 if joint == "Hips" else 6 + 3 * (order.index(joint) - 1)) + "ZXY".index(axis)

    frames = np.zeros((3, 6 + 3 * (len(order) - 1)))
    frames[:, 1] = 94.0  # the hips' height
    frames[1, col("LeftLeg", "X")] = 60.0
    frames[2, 0] = 10.0
    frames[2, col("LeftArm", "Z")] = -45.0
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {1 / 30:.7f}"]
    lines += [" ".join(f"{v:g}" for v in row) for row in frames]
    path.write_text("\n".join(["HIERARCHY", *lines]) + "\n")
    return path



_SESSION = '''
PROPS.body.height, PROPS.body.identity = 0.7, "nose-point-width-incr=0.5, chin-jaw-drop-incr=-0.25"
OUT["body"] = op("body_create")
arm = bpy.data.objects.get("body_armature")
body = bpy.data.objects.get("body")
OUT["objects"] = {o.name: o.type for o in bpy.data.objects}
OUT["body_modifiers"] = [[m.type, m.object.name if m.object else None] for m in body.modifiers] if body else []
OUT["body_parent"] = body.parent.name if body and body.parent else None
OUT["bones"] = [b.name for b in arm.data.bones] if arm else []
OUT["body_groups"] = sorted(g.name for g in body.vertex_groups) if body else []
OUT["body_params"] = json.loads(arm["nabc_body"]) if arm else None

# Garment from a program, with two design fields changed (a float and a choice)
OUT["programs"] = op("programs_load")
g = PROPS.garment
g.program = "tshirt"
OUT["fields"] = {f.name: [f.kind, f.value()] for f in g.fields}
g.fields["sleeve_length"].value_float = 0.5
g.fields["neck_style"].value_choice = json.dumps("v")
OUT["garment"] = op("garment_create")
image = bpy.data.images.get("NABC Pattern")
OUT["image"] = [image.size[0], image.size[1], image.packed_file is not None] if image else None
OUT["garment_json"] = g.garment_json
OUT["garment_info"] = json.load(open(g.garment_json)) if g.garment_json else None

# Garment from a pattern file (the program's own pattern.json, our format)
g.source = "FILE"
g.pattern_file = os.path.join(os.path.dirname(OUT["garment_json"]), "pattern.json")
OUT["garment_file"] = op("garment_create")
OUT["garment_file_info"] = json.load(open(g.garment_json))
g.source = "PROGRAM"

# Named pose at frame 1: rest arm hangs, a T-pose raises the wrist to the shoulder's height
rest = {n: list(arm.data.bones[n].head_local) for n in ("left_shoulder", "left_wrist")}
OUT["poses"] = op("poses_load")
OUT["pose_names"] = [p.name for p in PROPS.pose.poses]
SCENE.frame_set(1)
PROPS.pose.pose_name = "t_pose"
OUT["pose"] = op("pose_apply")
SCENE.frame_set(1)
bpy.context.view_layer.update()
OUT["rest_heads"] = rest
OUT["posed_heads"] = {n: list(arm.pose.bones[n].head) for n in rest}
act = arm.animation_data.action if arm.animation_data else None
OUT["named_action"] = [act.name, list(act.frame_range)] if act else None

# BVH clip from frame 10: a new action, the scene's rate and range follow the clip
SCENE.frame_set(10)
PROPS.pose.source = "BVH"
PROPS.pose.bvh_file = BVH
OUT["bvh"] = op("pose_apply")
act = arm.animation_data.action
OUT["bvh_action"] = [act.name, list(act.frame_range)]
OUT["scene_range"] = [SCENE.frame_start, SCENE.frame_end, SCENE.render.fps]
knee = {}
for f in (10, 11, 12):
    SCENE.frame_set(f)
    knee[f] = [list(arm.pose.bones["left_knee"].rotation_quaternion), list(arm.pose.bones["pelvis"].head)]
OUT["bvh_knee"] = knee
PROPS.pose.source = "NAMED"

# Export .glb and .fbx; the .fbx comes back into Blender
SCENE.frame_set(10)
OUT["glb"] = op("export", filepath=os.path.join(WORK, "export", "dressed.glb"), format="GLB")
OUT["fbx"] = op("export", filepath=os.path.join(WORK, "export", "dressed"), format="FBX")
before = set(bpy.data.objects)
bpy.ops.import_scene.fbx(filepath=os.path.join(WORK, "export", "dressed.fbx"))
OUT["fbx_objects"] = sorted(o.type for o in bpy.data.objects if o not in before)

# Model: generate and interpolate meshes with a trained model
if MODEL:
    PROPS.model.model_dir = MODEL
    OUT["model_load"] = op("model_load")
    m = PROPS.model
    m.resolution, m.mode = 32, "GENERATE"
    OUT["generate"] = op("model_run")
    m.mode, m.space, m.steps = "INTERPOLATE", "clothing", 2
    m.identity_b = json.loads(m.model_info)["identities"][-1]
    m.garment_b = json.loads(m.model_info)["garments"][-1]
    OUT["interpolate"] = op("model_run")
    m.mode, m.swap_clothing, m.swap_shape = "SWAP", True, True
    OUT["swap"] = op("model_run")
    OUT["model_collections"] = {c.name: sorted(o.name for o in c.objects) for c in bpy.data.collections
                                if c.name.startswith("NABC ") and c.name != "NABC Body"}

# The panels' draw code in every branch, against the real RNA: a layout that checks each property
# and operator it is asked to show (headless Blender has no window to draw in)
class Layout:
    calls = []
    def __getattr__(self, name):
        if name in ("row", "column", "box", "split"):
            return lambda *a, **k: Layout()
        if name in ("label", "separator", "template_icon", "progress"):
            return lambda *a, **k: Layout.calls.append(name)
        raise AttributeError(name)
    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, (data, name)
        Layout.calls.append(name)
    def prop_search(self, data, name, search_data, search_name, **kwargs):
        assert name in data.bl_rna.properties and search_name in search_data.bl_rna.properties, (name, search_name)
        Layout.calls.append(name)
    def operator(self, idname, **kwargs):
        group, op_name = idname.split(".")
        assert hasattr(getattr(bpy.ops, group), op_name), idname
        Layout.calls.append(idname)

from types import SimpleNamespace
panels = [getattr(bpy.types, n) for n in dir(bpy.types) if n.startswith("NABC_PT_")]
for state in [dict(g="PROGRAM", p="NAMED", m="GENERATE"), dict(g="FILE", p="BVH", m="INTERPOLATE"),
              dict(g="PROGRAM", p="NAMED", m="SWAP")]:
    PROPS.garment.source, PROPS.pose.source, PROPS.model.mode = state["g"], state["p"], state["m"]
    for panel in panels:
        panel.draw(SimpleNamespace(layout=Layout()), bpy.context)
OUT["panels"] = sorted(p.__name__ for p in panels)
OUT["panel_calls"] = sorted(set(Layout.calls))
'''


@pytest.fixture(scope="module")
def session(addon_zip, tiny_model, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("addon")
    bvh = write_bvh(tmp / "clip.bvh")
    model = tiny_model
    prelude = f"BVH = {str(bvh)!r}\nMODEL = {str(model) if model else ''!r}\n"
    return run_session(tmp / "session", addon_zip, prelude + _SESSION, timeout=600)


def test_body_is_a_rigged_armature_with_a_skinned_mesh(session):
    assert session["body"]["ok"], session["body"]
    assert session["objects"] == {"body_armature": "ARMATURE", "body": "MESH"}
    assert session["body_modifiers"] == [["ARMATURE", "body_armature"]]
    assert session["body_parent"] == "body_armature"
    assert session["bones"][:3] == ["pelvis", "spine1", "spine2"] and len(session["bones"]) == 20
    assert set(session["body_groups"]) <= set(session["bones"])
    params = session["body_params"]
    assert params["shape"] == {"height": 0.7, **{k: 0.5 for k in ("age", "gender", "muscle", "proportions", "weight")}}
    assert params["identity"] == {"nose-point-width-incr": 0.5, "chin-jaw-drop-incr": -0.25}
    assert "Traceback" not in session["stdout"] + session["stderr"]


def test_garment_from_a_program_loads_its_pattern_picture(session):
    assert session["programs"]["ok"] and session["garment"]["ok"], (session["programs"], session["garment"])
    assert session["fields"]["sleeve_length"][0] == "FLOAT" and session["fields"]["neck_style"] == ["CHOICE", "crew"]
    width, height, packed = session["image"]
    assert width > 32 and height > 32 and packed
    design = session["garment_info"]["design"]
    assert design["type"] == "tshirt" and design["sleeve_length"] == 0.5 and design["neck_style"] == "v"


def test_garment_from_a_pattern_file(session):
    assert session["garment_file"]["ok"], session["garment_file"]
    info = session["garment_file_info"]
    assert info["source"] == "file" and info["format"] == "ours"


def test_named_pose_keys_the_armature(session):
    assert session["poses"]["ok"] and "t_pose" in session["pose_names"]
    assert session["pose"]["ok"], session["pose"]
    _, (start, end) = session["named_action"]
    assert start == end == 1.0
    rest, posed = session["rest_heads"], session["posed_heads"]
    assert rest["left_shoulder"][2] - rest["left_wrist"][2] > 0.25  # the A-pose's arm hangs
    assert abs(posed["left_shoulder"][2] - posed["left_wrist"][2]) < 0.05  # the T-pose's is level
    assert posed["left_wrist"][0] - posed["left_shoulder"][0] > 0.4


def test_bvh_clip_is_retargeted_into_an_action(session):
    assert session["bvh"]["ok"], session["bvh"]
    name, (start, end) = session["bvh_action"]
    assert name.startswith("clip") and (start, end) == (10.0, 12.0)
    assert session["scene_range"] == [10, 12, 30]
    knee = session["bvh_knee"]
    # the clip bends the knee by 60 deg between its frames 0 and 1 (our rest knee is itself bent a little)
    bend = np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(knee["10"][0], knee["11"][0]))))))
    assert 55 < bend < 65, bend
    assert np.allclose(knee["10"][0], knee["12"][0], atol=1e-4)  # frame 2 leaves the leg as at frame 0
    moved = np.subtract(knee["12"][1], knee["10"][1])
    assert 0.05 < np.linalg.norm(moved) < 0.2  # 10 cm of the clip's hips, scaled to our legs


def test_export_glb_and_fbx(session, tmp_path):
    assert session["glb"]["ok"] and session["fbx"]["ok"], (session["glb"], session["fbx"])
    out = Path(session["glb"]["report"].rsplit(" to ", 1)[1])
    g = read_glb(out)
    names = {n.get("name") for n in g.doc["nodes"]}
    assert {"body_armature", "body", "pelvis", "left_wrist"} <= names
    assert len(g.doc["skins"]) == 1 and len(g.doc["skins"][0]["joints"]) == 20
    assert g.doc.get("animations")
    meshes = posed_meshes(g)
    assert [m.name for m in meshes] == ["body"] and len(meshes[0].rest) >= 13718
    assert out.with_suffix(".fbx").stat().st_size > 100_000
    assert session["fbx_objects"] == ["ARMATURE", "MESH"]


def test_model_generates_interpolates_and_swaps_into_meshes(session):
    assert session["model_load"]["ok"] and session["generate"]["ok"], (session["model_load"], session["generate"])
    assert session["interpolate"]["ok"], session["interpolate"]
    colls = session["model_collections"]
    assert colls["NABC Generate"] == ["sample000_body", "sample000_garment"]
    assert colls["NABC Interpolate"] == ["clothing_00_body", "clothing_00_garment", "clothing_01_body",
                                         "clothing_01_garment"]
    assert session["swap"]["ok"], session["swap"]
    assert {"a_body", "b_body", "a_with_b_clothing_shape_body"} <= set(colls["NABC Swap"])


def test_panels_draw_every_section(session):
    assert session["panels"] == sorted(f"NABC_PT_{n}" for n in ("main", "body", "garment", "drape", "pose", "model",
                                                                  "export"))
    calls = set(session["panel_calls"])
    assert {"neural_abc.body_create", "neural_abc.garment_create", "neural_abc.drape", "neural_abc.pose_apply",
            "neural_abc.model_run", "neural_abc.export", "template_icon"} <= calls
    assert {"gender", "proportions", "identity", "program", "pattern_file", "value_float", "value_choice",
            "bvh_file", "pose_name", "edge_length", "space", "swap_clothing"} <= calls
