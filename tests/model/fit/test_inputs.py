"""The fit's input layer on the real Anny mean body written the ways users' files come: PLY in
centimetres Y-up, OBJ in millimetres Z-up with a quad and negative indices, glTF, point clouds
with NaN rows, noise, a hole and outliers, turned bodies, and a depth map rendered from a pinhole
camera 2.5 m in front of the body; then the refusals, each naming the file and the flag."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.gltf import to_gltf_axes
from core.mesh import face_normals, sample_surface, surface_points, vertex_normals
from core.meshio import write_ply
from model.fit.camera import render_depth_faces
from model.fit.depth import load_depth
from model.fit.inputs import SOLE_Z, Camera, FitInputError, load_scan
from tests.gltf_files import GlbWriter

HEIGHT = 1.626  # the mean body, soles to crown (metres)
SIZE, K = (320, 240), (280.0, 280.0, 160.0, 120.0)  # image (width, height), fx fy cx cy
CAM_POS = np.array([0.0, -2.5, 0.0])
CAM_R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # rows: camera x right, y down, z forward in ours


@pytest.fixture(scope="module")
def body(body_model):
    """The mean body's skin (V, 3) metres, our frame, and its triangles (F, 3)."""
    v = body_model.mean_body().rest_vertices[0].detach().cpu().numpy().astype(np.float64)
    used, f = np.unique(np.asarray(body_model.shell_faces, np.int64), return_inverse=True)
    return v[used], f.reshape(-1, 3)


def centred(p):
    """p (N, 3) minus its horizontal mean and lowest z: shapes compare without the placement."""
    return p - np.array([p[:, 0].mean(), p[:, 1].mean(), p[:, 2].min()])


def turned(p, degrees):
    a = np.radians(degrees)
    r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return p @ r.T, r


def test_a_ply_in_centimetres_y_up_loads_back_to_our_frame(tmp_path, body):
    v, f = body
    path = tmp_path / "scan.ply"
    write_ply(path, np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1) * 100, f)
    fit = load_scan(path)
    r = fit.report
    assert (r["units"]["value"], r["up"]["value"], r["facing"]["value"]) == ("cm", "+y", "+z")
    assert r["units"]["height_m"] == pytest.approx(HEIGHT, abs=0.01) and r["facing"]["confidence"] > 0.9
    assert np.abs(centred(fit.points) - centred(v)).max() < 1e-3
    np.testing.assert_array_equal(fit.faces, f)
    # The first-guess placement of the mean body is nearly where the body model puts it.
    offset = (fit.points - v).mean(0)
    assert np.linalg.norm(offset[:2]) < 0.05 and abs(offset[2]) < 2e-3
    assert fit.points[:, 2].min() == pytest.approx(SOLE_Z, abs=2e-3)
    assert np.einsum("nc,nc->n", fit.normals, vertex_normals(v, f)).min() > 0.999
    raw = np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1).astype(np.float32) * 100
    np.testing.assert_allclose(raw @ fit.to_ours[:3, :3].T + fit.to_ours[:3, 3], fit.points, atol=1e-5)
    assert r["components"]["count"] == 1 and r["dropped_nonfinite"] == 0
    json.dumps(r)


def _obj_text(v, f):
    """OBJ lines: v, then faces in `a/b/c`, `a//c` and negative-index forms, and one quad in place
    of face 0 and its neighbour across the edge (a, b)."""
    a, b, c = f[0]
    j = int(np.nonzero(((f[:, 0] == b) & (f[:, 1] == a)) | ((f[:, 1] == b) & (f[:, 2] == a))
                       | ((f[:, 2] == b) & (f[:, 0] == a)))[0][0])
    d = next(int(i) for i in f[j] if i not in (a, b))
    lines = ["# a test scan", "o body"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + ["vt 0 0", "vn 0 0 1"]
    lines.append(f"f {a + 1} {d + 1}/1 {b + 1}//1 {c + 1}/1/1")  # fan: (a, d, b), (a, b, c)
    n = len(v)
    for k, tri in enumerate(f[1:], 1):
        if k == j:
            continue
        lines.append("f " + " ".join(f"{i - n}/1/1" if k % 2 else f"{i + 1}//1" for i in tri))
    return "\n".join(lines) + "\n"


def _cycles(f):
    """Triangles rotated so the smallest index comes first, sorted: orientation-preserving sets."""
    f = np.asarray(f)
    k = f.argmin(1)
    rolled = np.stack([f[np.arange(len(f)), (k + s) % 3] for s in range(3)], 1)
    return rolled[np.lexsort(rolled.T[::-1])]


def test_b_obj_in_millimetres_z_up_with_a_quad_and_negative_indices(tmp_path, body):
    v, f = body
    path = tmp_path / "scan.obj"
    path.write_text(_obj_text(v * 1000, f))
    fit = load_scan(path)
    r = fit.report
    assert (r["units"]["value"], r["up"]["value"], r["facing"]["value"]) == ("mm", "+z", "-y")
    assert np.abs(centred(fit.points) - centred(v)).max() < 1e-3
    np.testing.assert_array_equal(_cycles(fit.faces), _cycles(f))


def test_stl_off_and_ply_variants_read_through_trimesh(tmp_path, body):
    """Files from other tools: a binary STL in millimetres (every triangle apart: its corners are
    merged back into the body's vertices), an OFF in metres Y up, and two PLY variants our reader
    refuses, which trimesh reads: big-endian binary, and faces with a property after their list."""
    import struct

    import trimesh

    v, f = body
    yup = np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1)
    trimesh.Trimesh(v * 1000, f, process=False).export(tmp_path / "scan.stl")
    (tmp_path / "scan.off").write_text("OFF\n" + f"{len(v)} {len(f)} 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in yup)
                                       + "".join(f"3 {a} {b} {c}\n" for a, b, c in f))
    head = ("ply\nformat {} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n"
            "element face {}\nproperty list uchar int vertex_indices\n{}end_header\n")
    (tmp_path / "big_endian.ply").write_bytes(
        head.format("binary_big_endian", len(v), len(f), "").encode() + (v * 100).astype(">f4").tobytes()
        + b"".join(struct.pack(">Biii", 3, *tri) for tri in f))
    (tmp_path / "face_flags.ply").write_text(
        head.format("ascii", len(v), len(f), "property uchar flags\n") + "".join(f"{x} {y} {z}\n" for x, y, z in v * 100)
        + "".join(f"3 {a} {b} {c} 1\n" for a, b, c in f))
    for name, units, up in (("scan.stl", "mm", "+z"), ("scan.off", "m", "+y"), ("big_endian.ply", "cm", "+z"),
                            ("face_flags.ply", "cm", "+z")):
        fit = load_scan(tmp_path / name)
        r = fit.report
        assert (r["units"]["value"], r["up"]["value"], "trimesh" in r["format"]) == (units, up, True), (name, r)
        assert len(fit.points) == len(v) and len(fit.faces) == len(f), name
        assert np.abs(np.sort(centred(fit.points), 0) - np.sort(centred(v), 0)).max() < 1e-3, name


def test_glb_metres_y_up_in_a_translated_node(tmp_path, body):
    v, f = body
    w = GlbWriter()
    prim = {"attributes": {"POSITION": w.accessor(to_gltf_axes(v).astype(np.float32))},
            "indices": w.accessor(f.ravel().astype(np.uint32), 5125)}
    w.add("meshes", {"name": "scan", "primitives": [prim]})
    w.add("nodes", {"name": "scan", "mesh": 0, "translation": [0.3, 0.819, -0.2]})
    w.add("scenes", {"nodes": [0]})
    fit = load_scan(w.write(tmp_path / "scan.glb"))
    assert (fit.report["units"]["value"], fit.report["up"]["value"], fit.report["facing"]["value"]) == ("m", "+y", "+z")
    assert np.abs(centred(fit.points) - centred(v)).max() < 1e-3


def test_c_point_cloud_npy_drops_and_reports_nan_rows(tmp_path, body):
    v, _ = body
    cloud = v.copy()
    bad = [5, 100, 2000, 7000]
    cloud[bad[:3]] = np.nan
    cloud[bad[3], 1] = np.inf
    np.save(tmp_path / "cloud.npy", cloud)
    fit = load_scan(tmp_path / "cloud.npy")
    r = fit.report
    assert r["dropped_nonfinite"] == 4 and r["points_read"] == len(v) and r["points_kept"] == len(v) - 4
    assert fit.faces is None and fit.normals is None and r["format"] == "npy point cloud"
    assert (r["units"]["value"], r["up"]["value"], r["facing"]["value"]) == ("m", "+z", "-y")
    assert np.abs(centred(fit.points) - centred(np.delete(v, bad, 0))).max() < 1e-3


@pytest.mark.parametrize("degrees, axis", [(180, "+y"), (90, "+x")])
def test_d_a_turned_body_is_detected_and_turned_back(tmp_path, body, degrees, axis):
    v, _ = body
    np.save(tmp_path / "turned.npy", turned(v, degrees)[0])
    fit = load_scan(tmp_path / "turned.npy")
    assert fit.report["facing"]["value"] == axis and "snapped" in fit.report["facing"]["decided_by"]
    assert np.abs(centred(fit.points) - centred(v)).max() < 1e-3
    z = fit.points[:, 2] - fit.points[:, 2].min()
    toes, shins = fit.points[z < 0.04 * HEIGHT], fit.points[(z > 0.06 * HEIGHT) & (z < 0.12 * HEIGHT)]
    assert toes[:, 1].mean() < shins[:, 1].mean() - 0.03  # the toes end at -Y


def test_d_an_off_axis_body_keeps_the_measured_direction(tmp_path, body):
    v, f = body
    p, r = turned(v, 30)
    write_ply(tmp_path / "turned.ply", p, f)
    fit = load_scan(tmp_path / "turned.ply")
    assert "kept as measured" in fit.report["facing"]["decided_by"]
    err = fit.to_ours[:3, :3] @ r  # identity if the turn is undone exactly
    assert np.degrees(np.arccos(np.clip((np.trace(err) - 1) / 2, -1, 1))) < 8


def test_up_is_read_from_occupancy_in_every_standing_pose(tmp_path, body_model):
    """Walking and arms-up bodies as raw vertices (a scanner's dense face and hands included), in
    centimetres, Y up: the up sign comes out right (the end slices' widths misread the walk)."""
    import torch

    from model.body.poses import named_pose

    for pose in ("walk", "arms_up", "a_pose"):
        posed = body_model(beta_s=[[0.5] * 6], theta=torch.as_tensor(named_pose(pose)[None])).vertices[0].double().numpy()
        np.save(tmp_path / f"{pose}.npy", np.stack([posed[:, 0], posed[:, 2], -posed[:, 1]], 1) * 100)
        fit = load_scan(tmp_path / f"{pose}.npy", facing="+z")
        assert fit.report["up"]["value"] == "+y", (pose, fit.report["up"])


def test_d_an_unclear_facing_asks_for_the_flag(tmp_path):
    rng = np.random.default_rng(3)
    t, z = rng.uniform(0, 2 * np.pi, 20000), rng.uniform(0, 1.7, 20000)
    np.save(tmp_path / "pillar.npy", np.stack([0.25 * np.cos(t), 0.12 * np.sin(t), z], 1))
    with pytest.raises(FitInputError, match=r"pillar\.npy.*--up"):  # its halves fill the same space
        load_scan(tmp_path / "pillar.npy")
    with pytest.raises(FitInputError, match=r"pillar\.npy.*--facing"):
        load_scan(tmp_path / "pillar.npy", up="z")
    fit = load_scan(tmp_path / "pillar.npy", up="z", facing="-y")
    assert fit.report["facing"]["decided_by"] == "given"


def test_noisy_xyz_with_a_hole_and_outliers(tmp_path, body):
    v, f = body
    rng = np.random.default_rng(7)
    clean = surface_points(v, f, *sample_surface(v, f, 60000, rng))
    clean = clean[np.linalg.norm(clean - clean[clean[:, 0].argmax()], axis=1) > 0.08]  # a hole at the left hand
    noisy = clean + rng.normal(0, 0.002, clean.shape)
    outliers = rng.uniform(-1.5, 1.5, (30, 3))
    yup = np.concatenate([noisy, outliers]) @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T * 100  # (x, z, -y)
    np.savetxt(tmp_path / "scan.xyz", yup, fmt="%.4f", header="x y z (cm)")
    fit = load_scan(tmp_path / "scan.xyz")
    r = fit.report
    assert (r["units"]["value"], r["up"]["value"], r["facing"]["value"]) == ("cm", "+y", "+z")
    assert r["units"]["height_m"] == pytest.approx(HEIGHT, abs=0.02)
    d = fit.points[:len(clean)] - clean  # a pure translation plus the noise
    assert np.abs(d - np.median(d, 0)).std(0).max() < 0.003
    assert r["components"]["count"] > 1


def render_depth(v, f):
    """(depth (H, W) metres, 0 = background, face per pixel (H, W)) of the body seen by the
    camera CAM_POS / CAM_R / K (`model.fit.camera`, tested on an analytic sphere)."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = CAM_R.T, CAM_POS  # camera -> ours
    return render_depth_faces(v, f, Camera(pose=pose, intrinsics=K, size=SIZE))


@pytest.fixture(scope="module")
def depth_files(body, tmp_path_factory):
    """A 16-bit PNG in millimetres (a wall at 4 m behind the person), its mask, a float .npy in metres."""
    from PIL import Image

    v, f = body
    depth, face = render_depth(v, f)
    root = tmp_path_factory.mktemp("depth")
    mm = np.where(face >= 0, np.round(depth * 1000), 4000).astype(np.uint16)
    Image.fromarray(mm).save(root / "depth.png")
    Image.fromarray(((face >= 0) * 255).astype(np.uint8)).save(root / "mask.png")
    np.save(root / "depth.npy", np.where(face >= 0, depth, np.nan).astype(np.float32))
    return root, depth, face


def test_e_depth_map_back_projects_onto_the_body(body, depth_files):
    from scipy.spatial import cKDTree

    v, f = body
    root, _, face = depth_files
    fit = load_depth(root / "depth.png", intrinsics=K, mask=root / "mask.png")
    r = fit.report
    assert r["pixels"]["person"] == (face >= 0).sum() and r["pixels"]["valid"] == SIZE[0] * SIZE[1]
    # 9 mm pixels, and from hip height neither the crown nor the soles are seen: 1.601 m visible.
    assert r["height_m"] == pytest.approx(HEIGHT, abs=0.04)
    np.testing.assert_allclose(fit.camera.pose[:3, :3], CAM_R.T, atol=1e-9)  # camera axes in ours
    # Back to the body's frame through the true camera: within 5 mm of the surface.
    cam = (fit.points - fit.to_ours[:3, 3]) @ fit.to_ours[:3, :3]
    world = cam @ CAM_R + CAM_POS
    dense = surface_points(v, f, *sample_surface(v, f, 400_000, np.random.default_rng(0)))
    dist = cKDTree(dense).query(world)[0]
    assert dist.max() < 0.005 and np.median(dist) < 0.0015
    assert fit.points[:, 2].min() == pytest.approx(SOLE_Z, abs=0.02)
    # Normals point at the camera and mostly agree with the surface's.
    cam_ours = fit.camera.pose[:3, 3]
    assert (np.einsum("nc,nc->n", fit.normals, cam_ours - fit.points) > 0).all()
    true_n = face_normals(v, f)[0][face[fit.pixels[:, 0], fit.pixels[:, 1]]] @ CAM_R.T @ fit.to_ours[:3, :3].T
    assert np.median(np.degrees(np.arccos(np.clip(np.einsum("nc,nc->n", fit.normals, true_n), -1, 1)))) < 15
    assert fit.mask.shape == (SIZE[1], SIZE[0]) and fit.depth.max() == pytest.approx(4.0)
    json.dumps(r)


def test_e_depth_without_a_mask_and_as_float_metres(depth_files):
    root, _, face = depth_files
    by_mask = load_depth(root / "depth.png", intrinsics=K, mask=root / "mask.png")
    by_range = load_depth(root / "depth.png", intrinsics=K, max_depth=3.5)
    np.testing.assert_array_equal(by_range.mask, by_mask.mask)
    metres = load_depth(root / "depth.npy", intrinsics=K)
    assert metres.report["pixels"]["person"] == (face >= 0).sum()
    assert np.abs(metres.points - by_mask.points).max() < 1e-3  # the PNG rounds to whole millimetres


def _bad_cases(tmp_path, body, depth_files):
    from PIL import Image

    v, f = body
    root = depth_files[0]
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "empty.xyz").write_bytes(b"")
    np.save(tmp_path / "nan.npy", np.full((100, 3), np.nan))
    Image.fromarray(np.full((SIZE[1], SIZE[0]), 200, np.uint8)).save(tmp_path / "depth8.png")
    write_ply(tmp_path / "km.ply", v * 0.001, f)
    Image.fromarray(np.ones((10, 10), np.uint8)).save(tmp_path / "small_mask.png")
    return {
        "empty ply": (lambda: load_scan(tmp_path / "empty.ply"), "empty.ply", "not a PLY"),
        "empty xyz": (lambda: load_scan(tmp_path / "empty.xyz"), "empty.xyz", "0 points"),
        "all nan": (lambda: load_scan(tmp_path / "nan.npy"), "nan.npy", "0 points after dropping 100 NaN/Inf"),
        "8-bit depth": (lambda: load_depth(tmp_path / "depth8.png", intrinsics=K), "depth8.png", "8-bit"),
        "cx outside": (lambda: load_depth(root / "depth.png", intrinsics=(280, 280, 400, 120)), "depth.png",
                       "outside the 320x240 image: cx=400"),
        "km units": (lambda: load_scan(tmp_path / "km.ply"), "km.ply", "--units"),
        "depth scale": (lambda: load_depth(root / "depth.png", intrinsics=K, mask=root / "mask.png", depth_scale=0.01),
                        "depth.png", "--depth-scale"),
        "mask size": (lambda: load_depth(root / "depth.png", intrinsics=K, mask=tmp_path / "small_mask.png"),
                      "small_mask.png", "mask of the depth map's size"),
        "unknown format": (lambda: load_scan(tmp_path / "nan.3ds"), "nan.3ds", ".ply, .obj, .stl"),
        "no points": (lambda: load_scan(_saved(tmp_path / "none.npy", np.zeros((0, 3)))), "none.npy", "0 points"),
        "all-nan depth": (lambda: load_depth(_saved(tmp_path / "nan_depth.npy", np.full((SIZE[1], SIZE[0]), np.nan)),
                                             intrinsics=K), "nan_depth.npy", "0 person pixels"),
        # a focal length 10x too long shrinks the back-projected person to 16 cm
        "focal 10x": (lambda: load_depth(root / "depth.png", intrinsics=(2800, 2800, 160, 120), mask=root / "mask.png"),
                      "depth.png", "--intrinsics (fx=2800"),
        "rgb depth": (lambda: load_depth(_saved_png(tmp_path / "rgb.png", np.zeros((SIZE[1], SIZE[0], 3), np.uint8)),
                                         intrinsics=K), "rgb.png", "8-bit RGB PNG"),
        "depth as scan": (lambda: load_scan(root / "depth.png"), "depth.png", "--intrinsics"),
    }


def _saved(path, array):
    np.save(path, array)
    return path


def _saved_png(path, array):
    from PIL import Image

    Image.fromarray(array).save(path)
    return path


CASES = ["empty ply", "empty xyz", "all nan", "8-bit depth", "cx outside", "km units", "depth scale", "mask size",
         "unknown format", "no points", "all-nan depth", "focal 10x", "rgb depth", "depth as scan"]


@pytest.mark.parametrize("case", CASES)
def test_f_bad_inputs_name_the_file_and_the_fix(tmp_path, body, depth_files, case):
    call, name, words = _bad_cases(tmp_path, body, depth_files)[case]
    with pytest.raises(FitInputError) as info:
        call()
    assert name in str(info.value) and words in str(info.value), str(info.value)
