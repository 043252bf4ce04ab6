"""The glTF reader against files built byte by byte (tests/gltf_files.py), a trimesh export and a
Blender export: posing by glTF's own skinning rules, every sampler kind, node matrices, strided
and sparse accessors, and errors that name the file and the JSON field."""
from __future__ import annotations

import importlib.util
import json
import struct

import numpy as np
import pytest

from core.gltf import GLTF_TO_OURS, GltfError, from_gltf_axes, read_glb, to_gltf_axes
from core.gltf_pose import animation_times, posed_meshes, world_matrices
from tests.gltf_files import GlbWriter, quat, trs_matrix

# A strip along +x from 0 to 2 at y = 2 (under an armature root at y = 2), two quads per unit.
STRIP = np.array([[x, 2.0 + y, 0.0] for x in (0.0, 1.0, 2.0) for y in (0.0, 0.1)])
STRIP_FACES = np.array([[0, 2, 1], [1, 2, 3], [2, 4, 3], [3, 4, 5]])


def _rot_z(angle):
    return trs_matrix(angle=angle)[:3, :3]


def _two_bone_strip(tmp_path, interpolation="LINEAR", times=(0.0, 1.0), angles=(0.0, 2 * np.pi / 3)):
    """Root (t = (0,2,0)) -> bone0 -> bone1 (t = (1,0,0)); a strip weighted 1 / 0.5-0.5 / 1 along x;
    the mesh node is moved by (5,0,0), which skinning must ignore; bone1 turns about z."""
    w = GlbWriter()
    w.add("nodes", {"name": "Armature", "translation": [0, 2, 0], "children": [1]})
    w.add("nodes", {"name": "bone0", "children": [2]})
    w.add("nodes", {"name": "bone1", "translation": [1, 0, 0]})
    ibm = np.stack([trs_matrix((0, -2, 0)), trs_matrix((-1, -2, 0))])
    skin = w.add("skins", {"joints": [1, 2], "skeleton": 0, "inverseBindMatrices": w.accessor(ibm)})
    joints = np.array([[0, 1, 0, 0]] * 6)
    weights = np.array([[1, 0, 0, 0]] * 2 + [[0.5, 0.5, 0, 0]] * 2 + [[0, 1, 0, 0]] * 2, float)
    attrs = {"POSITION": w.accessor(STRIP), "JOINTS_0": w.accessor(joints, 5123), "WEIGHTS_0": w.accessor(weights)}
    prim = {"attributes": attrs, "indices": w.accessor(STRIP_FACES.ravel(), 5125)}
    w.add("meshes", {"name": "strip", "primitives": [prim]})
    w.add("nodes", {"name": "body", "mesh": 0, "skin": skin, "translation": [5, 0, 0]})
    w.add("scenes", {"nodes": [0, 3]})
    keys = np.array([quat(a) for a in angles])
    w.add("animations", {"name": "bend", "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}],
                         "samplers": [{"input": w.accessor(np.array(times)), "output": w.accessor(keys),
                                       "interpolation": interpolation}]})
    return w.write(tmp_path / "strip.glb")


def _expected_strip(angle):
    """Hand LBS: bone0 stays, bone1 turns by `angle` about z around its head (1, 2, 0)."""
    head = np.array([1.0, 2.0, 0.0])
    by_bone1 = (STRIP - head) @ _rot_z(angle).T + head
    w1 = np.array([0, 0, 0.5, 0.5, 1, 1])[:, None]
    return (1 - w1) * STRIP + w1 * by_bone1


def test_two_bone_strip_poses_by_the_spec(tmp_path):
    g = read_glb(_two_bone_strip(tmp_path))
    assert animation_times(g).tolist() == [0.0, 1.0] and animation_times(g, "bend").tolist() == [0.0, 1.0]
    (m,) = posed_meshes(g)
    assert (m.name, m.mesh_name, m.joint_names) == ("body", "strip", ("bone0", "bone1"))
    assert np.array_equal(m.faces, STRIP_FACES) and m.faces.dtype == np.int64
    # the mesh node's (5, 0, 0) is ignored (spec): the static pose is the bind pose, and so is rest
    assert np.allclose(m.posed, STRIP) and np.allclose(m.rest, STRIP)
    # slerp, not a normalised lerp: a quarter of a 120 degree turn is exactly 30 degrees.
    assert np.allclose(posed_meshes(g, 0.25)[0].posed, _expected_strip(np.pi / 6), atol=1e-12)
    assert np.allclose(posed_meshes(g, 0.5, "bend")[0].posed, _expected_strip(np.pi / 3), atol=1e-12)
    assert np.allclose(posed_meshes(g, 7.0)[0].posed, _expected_strip(2 * np.pi / 3), atol=1e-12)  # clamped
    assert np.allclose(posed_meshes(g, -1.0)[0].posed, STRIP, atol=1e-12)
    assert np.allclose(posed_meshes(g, 0.5)[0].rest, STRIP)  # rest ignores the animation


def test_linear_rotation_takes_the_short_arc(tmp_path):
    # 0 -> 270 degrees stored as quaternions with positive dot: q(270) = -q(-90), so the short arc is -90.
    g = read_glb(_two_bone_strip(tmp_path, angles=(0.0, 1.5 * np.pi)))
    assert np.allclose(posed_meshes(g, 0.5)[0].posed, _expected_strip(-np.pi / 4), atol=1e-12)


def test_step_keeps_the_previous_key(tmp_path):
    g = read_glb(_two_bone_strip(tmp_path, "STEP", times=(0.0, 1.0, 2.0), angles=(0.0, 0.5, 1.0)))
    for t, angle in [(0.99, 0.0), (1.0, 0.5), (1.5, 0.5), (2.0, 1.0), (9.0, 1.0)]:
        assert np.allclose(posed_meshes(g, t)[0].posed, _expected_strip(angle), atol=1e-12), t


def _moving_triangle(tmp_path, interpolation, times, values):
    w = GlbWriter()
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    w.add("meshes", {"primitives": [{"attributes": {"POSITION": w.accessor(tri)}}]})
    w.add("nodes", {"name": "tri", "mesh": 0})
    w.add("animations", {"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
                         "samplers": [{"input": w.accessor(np.array(times, float)),
                                       "output": w.accessor(np.array(values, float)), "interpolation": interpolation}]})
    return tri, read_glb(w.write(tmp_path / "tri.glb"))


def test_cubicspline_is_hermite_with_tangents_scaled_by_the_key_interval(tmp_path):
    # keys at t = 0 and 2; per key: in-tangent, value, out-tangent. x: 0 -> 1 with out-tangent 1, in-tangent 0.
    values = [[9, 9, 9], [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0], [9, 9, 9]]
    tri, g = _moving_triangle(tmp_path, "CUBICSPLINE", [0, 2], values)
    assert g.doc["meshes"][0]["primitives"][0].get("indices") is None  # non-indexed: faces are 0, 1, 2
    (m,) = posed_meshes(g, 1.0)
    # s = 0.5, dt = 2: p = 0.5 v0 + (0.125 dt) b0 + 0.5 v1 - (0.125 dt) a1 = 0.25 + 0.5
    assert m.faces.tolist() == [[0, 1, 2]] and np.allclose(m.posed, tri + [0.75, 0, 0], atol=1e-12)
    s = 0.25  # t = 0.5
    x = (s**3 - 2 * s**2 + s) * 2 + (-2 * s**3 + 3 * s**2)
    assert np.allclose(posed_meshes(g, 0.5)[0].posed, tri + [x, 0, 0], atol=1e-12)
    assert np.allclose(posed_meshes(g, 3.0)[0].posed, tri + [1, 0, 0]) and np.allclose(posed_meshes(g, -1)[0].posed, tri)


def test_six_influences_across_joints_0_and_joints_1(tmp_path):
    w = GlbWriter()
    offsets = np.eye(6, 3) * np.arange(1, 7)[:, None] + np.array([0, 0, 0.5])  # each joint moved by its own offset
    for d in offsets:
        w.add("nodes", {"translation": d.tolist()})
    skin = w.add("skins", {"joints": [0, 1, 2, 3, 4, 5]})  # no inverseBindMatrices: identity
    v = np.array([[0.0, 0, 0], [1, 1, 1], [2, 0, 1]])
    j0, j1 = np.array([[0, 1, 2, 3]] * 3), np.array([[4, 5, 0, 0]] * 3)
    w0 = np.array([[0.1, 0.2, 0.1, 0.2]] * 3)
    w1 = np.array([[51, 51, 0, 0]] * 3)  # normalized ubyte: 0.2 each
    attrs = {"POSITION": w.accessor(v), "JOINTS_0": w.accessor(j0, 5121), "WEIGHTS_0": w.accessor(w0),
             "JOINTS_1": w.accessor(j1, 5121), "WEIGHTS_1": w.accessor(w1, 5121, normalized=True)}
    w.add("meshes", {"primitives": [{"attributes": attrs}]})
    w.add("nodes", {"mesh": 0, "skin": skin})
    (m,) = posed_meshes(read_glb(w.write(tmp_path / "six.glb")))
    weights = np.array([0.1, 0.2, 0.1, 0.2, 0.2, 0.2])
    assert m.joints.shape == (3, 8) and np.allclose(m.weights[0, :6], weights)
    assert np.allclose(m.posed, v + weights @ offsets, atol=1e-12)
    assert not np.allclose(m.posed, v + weights[:4] @ offsets[:4] / 0.6)  # the second set matters


def test_node_matrix_and_interleaved_stride(tmp_path):
    w = GlbWriter()
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    n = np.array([[0.0, 0, 1]] * 4)
    pos, nrm = w.interleaved([v, n], pad=4)  # stride 28: 12 + 12 + 4 bytes of padding
    assert w.doc["bufferViews"][-1]["byteStride"] == 28
    w.add("meshes", {"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "mode": 5}]})  # a strip
    parent = trs_matrix((1, 2, 3), np.pi / 2, axis=1)
    w.add("nodes", {"matrix": parent.T.ravel().tolist(), "children": [1]})  # column-major
    w.add("nodes", {"mesh": 0, "translation": [0, 0, 1], "scale": [2, 2, 2]})
    g = read_glb(w.write(tmp_path / "m.glb"))
    child = trs_matrix((0, 0, 1)) @ np.diag([2.0, 2, 2, 1])
    assert np.allclose(world_matrices(g)[1], parent @ child)
    (m,) = posed_meshes(g)
    expected = (np.c_[v, np.ones(4)] @ (parent @ child).T)[:, :3]
    assert np.allclose(m.posed, expected) and np.allclose(m.rest, expected)
    assert np.allclose(m.normals, [[1, 0, 0]] * 4)  # +z turned 90 degrees about y
    assert m.faces.tolist() == [[0, 1, 2], [1, 3, 2]]  # spec: p_i = (v_i, v_{i+1+i%2}, v_{i+2-i%2})


def test_sparse_and_normalized_signed_accessors(tmp_path):
    w = GlbWriter()
    base = w.accessor(np.zeros((4, 3)))
    sparse = {"count": 2, "indices": {"bufferView": w.view(np.array([1, 3], "<u2").tobytes()), "componentType": 5123},
              "values": {"bufferView": w.view(np.array([[1, 2, 3], [4, 5, 6]], "<f4").tobytes())}}
    w.doc["accessors"][base]["sparse"] = sparse
    w.add("accessors", {"componentType": 5126, "count": 2, "type": "VEC3", "sparse": sparse})  # no bufferView: zeros
    signed = w.accessor(np.array([-128, -127, 0, 127]), 5120, normalized=True)
    g = read_glb(w.write(tmp_path / "s.glb"))
    assert g.accessor(base).tolist() == [[0, 0, 0], [1, 2, 3], [0, 0, 0], [4, 5, 6]]
    with pytest.raises(GltfError, match=r"accessors\[1\]\.sparse\.indices: index 3 >= accessor count 2"):
        g.accessor(1)
    assert np.allclose(g.accessor(signed), [-1, -1, 0, 1])


def test_morph_targets_with_default_and_animated_weights(tmp_path):
    w = GlbWriter()
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    target = {"POSITION": w.accessor(np.array([[0.0, 0, 1]] * 3))}
    w.add("meshes", {"weights": [0.5], "primitives": [{"attributes": {"POSITION": w.accessor(tri)},
                                                       "targets": [target]}]})
    w.add("nodes", {"mesh": 0})
    w.add("animations", {"channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
                         "samplers": [{"input": w.accessor(np.array([0.0, 1])), "output": w.accessor(np.array([0.0, 2]))}]})
    g = read_glb(w.write(tmp_path / "morph.glb"))
    assert np.allclose(posed_meshes(g)[0].posed, tri + [0, 0, 0.5])
    m = posed_meshes(g, 0.75)[0]  # the animated weight 1.5 replaces the default 0.5; rest keeps the default
    assert np.allclose(m.posed, tri + [0, 0, 1.5]) and np.allclose(m.rest, tri + [0, 0, 0.5])


def test_axes_conversion():
    p = np.array([[1.0, 2, 3], [0, 1, 0]])  # glTF: +Y up
    ours = from_gltf_axes(p)
    assert ours.tolist() == [[1, -3, 2], [0, 0, 1]] and np.allclose(ours, p @ GLTF_TO_OURS.T)
    assert np.allclose(to_gltf_axes(ours), p) and np.isclose(np.linalg.det(GLTF_TO_OURS), 1)
    assert from_gltf_axes([0.0, 0, 1]).tolist() == [0, -1, 0]  # glTF forward (+Z) is our forward (-Y)


def _broken(tmp_path, edit):
    """A valid one-triangle file, then `edit(writer)` or a byte edit; returns the path."""
    w = GlbWriter()
    w.add("meshes", {"primitives": [{"attributes": {"POSITION": w.accessor(np.eye(3))}}]})
    w.add("nodes", {"mesh": 0})
    data = edit(w) or w.glb()
    path = tmp_path / "broken.glb"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda w: b"GLTF" + w.glb()[4:], r"broken\.glb: header\.magic: expected b'glTF'"),
    (lambda w: w.glb()[:-8], r"broken\.glb: chunks\[1\]\.chunkLength: BIN chunk declares 36 bytes but only 28 remain"),
    (lambda w: w.glb(byte_length=len(w.bin) + 12), r"broken\.glb: buffers\[0\]\.byteLength: declares 48 bytes but the BIN"),
    (lambda w: w.doc["accessors"][0].update(count=4), r"broken\.glb: accessors\[0\]\.count: 4 elements of 12 bytes"),
    (lambda w: w.doc["accessors"][0].update(byteOffset=8), r"broken\.glb: accessors\[0\]\.count: .* byteOffset 8"),
    (lambda w: w.doc["bufferViews"][0].update(byteLength=400), r"broken\.glb: bufferViews\[0\]\.byteLength: bytes 0\.\.400"),
    (lambda w: w.doc["accessors"][0].update(componentType=5124), r"broken\.glb: accessors\[0\]\.componentType: unsupported"),
    (lambda w: w.doc["accessors"][0].pop("count") and None, r"broken\.glb: accessors\[0\]\.count: required field is missing"),
    (lambda w: w.doc["accessors"][0].update(type="VEC5"), r"broken\.glb: accessors\[0\]\.type: unknown type 'VEC5'"),
    (lambda w: w.doc["nodes"][0].update(mesh=3), r"broken\.glb: nodes\[0\]\.mesh: 3 is not an index into meshes"),
    (lambda w: w.doc["asset"].update(version="1.0"), r"broken\.glb: asset\.version: expected glTF 2\.x"),
    (lambda w: w.doc.update(extensionsRequired=["KHR_draco_mesh_compression"]), r"extensionsRequired: unsupported"),
    (lambda w: w.glb()[:8] + struct.pack("<I", 9999) + w.glb()[12:], r"broken\.glb: header\.length: declares 9999"),
    (lambda w: w.glb()[:4] + struct.pack("<I", 1) + w.glb()[8:], r"broken\.glb: header\.version: GLB version 1"),
], ids=["magic", "truncated-file", "short-bin", "accessor-past-view", "offset-past-view", "view-past-buffer",
        "component-type", "missing-count", "type", "mesh-index", "asset-version", "draco", "header-length", "version"])
def test_errors_name_the_file_and_the_field(tmp_path, edit, message):
    with pytest.raises(GltfError, match=message):
        posed_meshes(read_glb(_broken(tmp_path, edit)))


def test_joint_outside_the_skin_is_refused(tmp_path):
    w = GlbWriter()
    w.add("nodes", {})
    v = np.eye(3)
    attrs = {"POSITION": w.accessor(v), "JOINTS_0": w.accessor(np.array([[0, 0, 0, 0], [3, 0, 0, 0], [0, 0, 0, 0]]), 5121),
             "WEIGHTS_0": w.accessor(np.array([[1.0, 0, 0, 0]] * 3))}
    w.add("meshes", {"primitives": [{"attributes": attrs}]})
    w.add("nodes", {"mesh": 0, "skin": w.add("skins", {"joints": [0]})})
    with pytest.raises(GltfError, match=r"j\.glb: meshes\[0\]\.primitives\[0\]\.attributes\.JOINTS_0: joint 3"):
        posed_meshes(read_glb(w.write(tmp_path / "j.glb")))


def test_gltf_json_with_a_data_uri_or_a_bin_file(tmp_path):
    import base64

    w = GlbWriter()
    w.add("meshes", {"primitives": [{"attributes": {"POSITION": w.accessor(np.eye(3))}}]})
    w.add("nodes", {"mesh": 0})
    w.doc["buffers"][0] = {"byteLength": len(w.bin), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(bytes(w.bin)).decode()}
    (tmp_path / "a.gltf").write_text(json.dumps(w.doc))
    assert np.allclose(posed_meshes(read_glb(tmp_path / "a.gltf"))[0].posed, np.eye(3))
    (tmp_path / "b data.bin").write_bytes(bytes(w.bin))
    w.doc["buffers"][0]["uri"] = "b%20data.bin"
    (tmp_path / "b.gltf").write_text(json.dumps(w.doc))
    assert np.allclose(posed_meshes(read_glb(tmp_path / "b.gltf"))[0].posed, np.eye(3))
    w.doc["buffers"][0]["uri"] = "missing.bin"
    (tmp_path / "c.gltf").write_text(json.dumps(w.doc))
    with pytest.raises(GltfError, match=r"c\.gltf: buffers\[0\]\.uri: cannot read 'missing\.bin'"):
        read_glb(tmp_path / "c.gltf")


def test_a_trimesh_box_reads_back(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    (tmp_path / "box.glb").write_bytes(box.export(file_type="glb"))
    (m,) = posed_meshes(read_glb(tmp_path / "box.glb"))
    assert np.allclose(m.posed, box.vertices, atol=1e-6) and np.array_equal(m.faces, box.faces)


def _blender_strip(bpy, n_bones=6):
    """A chain of bones along +x under an armature object at (0.3, 0, 0.2), a flat-shaded UV'd strip
    parented to it (offset (0, 0.05, 0)) with up to 6 groups a vertex, bones keyed at frames 3 and 12."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = 24, 1, 20
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    scene.collection.objects.link(arm)
    arm.location = (0.3, 0.0, 0.2)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for i in range(n_bones):
        bone = arm.data.edit_bones.new(f"bone{i}")
        bone.head, bone.tail = (0.4 * i, 0, 0), (0.4 * (i + 1), 0, 0)
        bone.parent = arm.data.edit_bones[f"bone{i - 1}"] if i else None
    bpy.ops.object.mode_set(mode="OBJECT")
    xs = np.linspace(0, 0.4 * n_bones, 13)
    verts = [(x, y, 0.0) for x in xs for y in (0.0, 0.1)]
    mesh = bpy.data.meshes.new("StripMesh")
    mesh.from_pydata(verts, [], [(2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1) for i in range(len(xs) - 1)])
    mesh.uv_layers.new(name="UVMap")  # per-face UVs: the exporter must split vertices
    obj = bpy.data.objects.new("Strip", mesh)
    scene.collection.objects.link(obj)
    obj.parent, obj.location = arm, (0.0, 0.05, 0.0)
    groups = [obj.vertex_groups.new(name=f"bone{i}") for i in range(n_bones)]
    weights = np.exp(-(np.arange(n_bones) + 0.5 - np.repeat(xs, 2)[:, None] / 0.4) ** 2)
    weights[::5] += 0.05  # every fifth vertex gets all six bones
    weights = np.where(weights < 0.02, 0, weights)
    weights /= weights.sum(1, keepdims=True)
    for v, row in enumerate(weights):
        for i in np.flatnonzero(row):
            groups[i].add([v], float(row[i]), "REPLACE")
    obj.modifiers.new("Armature", "ARMATURE").object = arm
    arm.animation_data_create().action = bpy.data.actions.new("Bend")
    for frame, s in ((3, 0.0), (12, 1.0)):
        for i, pb in enumerate(arm.pose.bones):
            pb.rotation_quaternion = (np.cos(0.25 * s), 0.05 * s * i, 0.0, np.sin(0.25 * s))
            pb.rotation_quaternion.normalize()
            pb.keyframe_insert("rotation_quaternion", frame=frame)
    return scene, obj, weights


def _blender_world_vertices(bpy, scene, obj, frame):
    """(V, 3) Blender's evaluated (deformed) mesh at `frame`, world space, Z-up."""
    scene.frame_set(frame)
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    co = np.array([v.co for v in mesh.vertices], np.float64)
    world = np.array(evaluated.matrix_world, np.float64)
    evaluated.to_mesh_clear()
    return co @ world[:3, :3].T + world[:3, 3]


@pytest.mark.blender
@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs bpy")
def test_blender_export_poses_like_blender(tmp_path):
    import bpy

    scene, obj, weights = _blender_strip(bpy)
    props = {p.identifier for p in bpy.ops.export_scene.gltf.get_rna_type().properties}
    assert {"export_format", "export_animations", "export_yup", "export_all_influences"} <= props
    bind = _blender_world_vertices(bpy, scene, obj, 3)  # frame 3: every bone at rest
    path = tmp_path / "strip.glb"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_animations=True, export_yup=True,
                              export_all_influences=True)
    g = read_glb(path)
    times = animation_times(g, "Bend")
    assert np.allclose([times[0], times[-1]], [3 / 24, 12 / 24], atol=1e-6)  # frame / fps, not (frame - 1) / fps
    (m,) = posed_meshes(g)
    assert (m.name, m.mesh_name, m.joint_names) == ("Strip", "StripMesh", tuple(f"bone{i}" for i in range(6)))
    assert [n["name"] for n in g.doc["nodes"] if "children" in n and 6 in n["children"]] == ["Rig"]
    assert np.allclose(m.posed, m.rest, atol=1e-6)  # the nodes' static TRS is the armature's rest pose
    # Vertices come back split (per-face UVs) and reordered: match them to Blender's by bind position.
    rest = from_gltf_axes(m.rest)
    dist = np.linalg.norm(rest[:, None] - bind[None], axis=-1)
    match = dist.argmin(1)
    assert dist.min(1).max() < 1e-6 and len(m.rest) > len(bind) and set(match) == set(range(len(bind)))
    assert "JOINTS_1" in g.doc["meshes"][0]["primitives"][0]["attributes"]
    assert np.array_equal((m.weights > 0).sum(1), (weights > 0).sum(1)[match]) and (weights > 0).sum(1).max() == 6
    assert np.allclose(m.weights.sum(1), 1, atol=1e-6)
    for frame in (3, 7, 12, 16):
        blender = _blender_world_vertices(bpy, scene, obj, frame)
        ours = from_gltf_axes(posed_meshes(g, frame / scene.render.fps, "Bend")[0].posed)
        assert np.abs(ours - blender[match]).max() < 1e-4, frame
    assert np.abs(from_gltf_axes(posed_meshes(g, 12 / 24)[0].posed) - bind[match]).max() > 0.1  # it did bend
