"""Depth frames as depth sensors and PCL write them: the PCD reader (its three encodings and its
LZF streams), an organised cloud read as a depth map with its intrinsics fitted to its points,
and one person picked out of a frame with a floor, a wall and a second person partly in front,
from a box around them, seen by a camera pitched down 5 degrees. The people are the real Anny
mean body."""
from __future__ import annotations

import numpy as np
import pytest

from core.pcd import PcdError, lzf_decompress, pcd_is_organised, read_pcd
from model.fit.camera import render_depth_faces
from model.fit.depth import load_depth
from model.fit.inputs import Camera, FitInputError, load_scan
from tests.model.fit.test_inputs import HEIGHT, body  # noqa: F401 (a fixture)

SIZE, K = (400, 300), (280.0, 280.0, 199.5, 149.5)  # (width, height), fx fy cx cy
PITCH = np.radians(5.0)  # the camera looks this far below level


def literal_lzf(data: bytes) -> bytes:
    """A valid LZF stream of data in literal runs only (the decompressor's simplest input)."""
    out = bytearray()
    for k in range(0, len(data), 32):
        chunk = data[k:k + 32]
        out += bytes([len(chunk) - 1]) + chunk
    return bytes(out)


def write_pcd(path, points: np.ndarray, encoding: str, extra_rgb: bool = True) -> None:
    """points (H, W, 3) or (N, 3) float32 as a PCD file with fields x y z [rgb] in `encoding`."""
    organised = points.ndim == 3
    h, w = (points.shape[0], points.shape[1]) if organised else (1, len(points))
    flat = points.reshape(-1, 3).astype(np.float32)
    rgb = np.full(len(flat), 0x00FF8000, np.uint32)
    fields = "x y z rgb" if extra_rgb else "x y z"
    head = (f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\n"
            f"SIZE {'4 4 4 4' if extra_rgb else '4 4 4'}\nTYPE {'F F F U' if extra_rgb else 'F F F'}\n"
            f"COUNT {'1 1 1 1' if extra_rgb else '1 1 1'}\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {w * h}\nDATA {encoding}\n").encode()
    if encoding == "ascii":
        cols = [flat[:, 0], flat[:, 1], flat[:, 2]] + ([rgb.astype(np.float64)] if extra_rgb else [])
        body_bytes = "\n".join(" ".join(repr(float(x)) if not np.isnan(x) else "nan" for x in row)
                               for row in zip(*cols)).encode()
    elif encoding == "binary":
        rec = np.zeros(len(flat), [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + ([("rgb", "<u4")] if extra_rgb else []))
        rec["x"], rec["y"], rec["z"] = flat.T
        if extra_rgb:
            rec["rgb"] = rgb
        body_bytes = rec.tobytes()
    else:  # binary_compressed: one array per field, then LZF
        raw = flat[:, 0].tobytes() + flat[:, 1].tobytes() + flat[:, 2].tobytes() + (rgb.tobytes() if extra_rgb else b"")
        packed = literal_lzf(raw)
        body_bytes = np.array([len(packed), len(raw)], "<u4").tobytes() + packed
    path.write_bytes(head + body_bytes)


def test_lzf_literals_back_references_and_overlaps():
    assert lzf_decompress(literal_lzf(b"hello world"), 11) == b"hello world"
    # "ab", then 6 bytes from 2 back (overlapping: the pattern repeats), then 3 bytes from 8 back
    stream = bytes([1]) + b"ab" + bytes([(6 - 2) << 5, 2 - 1]) + bytes([(3 - 2) << 5, 8 - 1])
    assert lzf_decompress(stream, 11) == b"abababababa"
    # a long reference (length >= 9 takes an extra byte): 20 copies of "x"
    stream = bytes([0]) + b"x" + bytes([7 << 5, 20 - 9, 0])
    assert lzf_decompress(stream, 21) == b"x" * 21
    with pytest.raises(PcdError, match="before the start"):
        lzf_decompress(bytes([0]) + b"a" + bytes([1 << 5, 5]), 4)
    with pytest.raises(PcdError, match="header says 12"):
        lzf_decompress(literal_lzf(b"hello world"), 12)


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_every_encoding_reads_the_same_points(tmp_path, encoding):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(6, 5, 3)).astype(np.float32)
    pts[2, 3] = np.nan
    write_pcd(tmp_path / "c.pcd", pts, encoding)
    cloud = read_pcd(tmp_path / "c.pcd")
    assert cloud.organised and cloud.points.shape == (6, 5, 3) and pcd_is_organised(tmp_path / "c.pcd")
    np.testing.assert_array_equal(cloud.points, pts.astype(np.float64))
    assert cloud.colours.shape == (6, 5, 3) and (cloud.colours == [255, 128, 0]).all()  # 0x00FF8000, PCL's packing
    write_pcd(tmp_path / "u.pcd", pts.reshape(-1, 3), encoding, extra_rgb=False)
    flat = read_pcd(tmp_path / "u.pcd")
    assert not flat.organised and not pcd_is_organised(tmp_path / "u.pcd") and flat.colours is None
    np.testing.assert_array_equal(flat.points, pts.reshape(-1, 3).astype(np.float64))


def camera() -> Camera:
    """2.5 m in front of the body at hip height, looking along +Y and pitched down by PITCH."""
    c, s = np.cos(PITCH), np.sin(PITCH)
    forward, down = np.array([0.0, c, -s]), np.array([0.0, -s, -c])
    pose = np.eye(4)
    pose[:3, :3] = np.stack([np.array([1.0, 0, 0]), down, forward], 1)  # columns: camera x, y, z in ours
    pose[:3, 3] = [0.0, -2.5, 0.0]
    return Camera(pose=pose, intrinsics=K, size=SIZE)


@pytest.fixture(scope="module")
def frame(body):
    """(camera-frame points (H, W, 3) NaN = none, which object each pixel shows (H, W): 0 the
    person, 1 a second person 25 cm nearer and 45 cm to the right, 2 the floor, 3 a wall, -1 none).
    The people are rasterised; the floor (z at the soles) and the wall (y = 1.5 m) are hit by the
    pixels' rays analytically (the rasteriser is slow on triangles that fill the image)."""
    v, f = body
    floor_z = v[:, 2].min()
    cam = camera()
    depth, face = render_depth_faces(np.concatenate([v, v + np.array([0.45, -0.25, 0.0])]),
                                     np.concatenate([f, f + len(v)]), cam)
    which = np.where(face >= 0, (face >= len(f)).astype(np.int64), -1)
    fx, fy, cx, cy = K
    vv, uu = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    ray = np.stack([(uu - cx) / fx, (vv - cy) / fy, np.ones(uu.shape)], -1) @ cam.pose[:3, :3].T  # ours, z_cam = 1
    origin = cam.pose[:3, 3]
    for label, axis, level in ((2, 2, floor_z), (3, 1, 1.5)):  # the plane ours[axis] = level
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (level - origin[axis]) / ray[..., axis]
        hit = origin + t[..., None] * ray
        inside = (t > 0) & ((hit[..., 1] < 1.5) if label == 2 else (hit[..., 2] > floor_z))
        nearer = inside & ((depth == 0) | (t < depth))
        depth, which = np.where(nearer, t, depth), np.where(nearer, label, which)
    z = np.where(depth > 0, depth, np.nan)
    return np.stack([(uu - cx) * z / fx, (vv - cy) * z / fy, z], -1).astype(np.float32), which


def box_of(which: np.ndarray, label: int, margin: int) -> tuple[int, int, int, int]:
    rows, cols = np.nonzero(which == label)
    return cols.min() - margin, rows.min() - margin, cols.max() + 1 + margin, rows.max() + 1 + margin


def test_one_person_from_a_box_in_a_frame_with_a_floor_a_wall_and_another_person(tmp_path, frame, body):
    points, which = frame
    write_pcd(tmp_path / "frame.pcd", points, "binary_compressed")
    box = box_of(which, 0, margin=8)
    # the box takes in floor, wall and the nearer person's shoulder: the selection must drop them
    inside = which[box[1]:box[3], box[0]:box[2]]
    assert {1, 2, 3} <= set(np.unique(inside).tolist())
    fit = load_depth(tmp_path / "frame.pcd", box=box)
    r = fit.report
    np.testing.assert_allclose(r["intrinsics"], K, atol=1e-3)  # fitted to the cloud's own points
    assert fit.picture.shape == points.shape and (fit.picture == [255, 128, 0]).all()  # the frame's colours
    # every pixel taken is the person's; of the person's pixels more than the floor gap (5 cm)
    # above the floor, all but the forearm that the other person's arm cuts off (3%) and the
    # fingers (all edge at 150 pixels a person) are taken
    cam = camera()
    world = points.astype(np.float64) @ cam.pose[:3, :3].T + cam.pose[:3, 3]
    above = world[..., 2] > body[0][:, 2].min() + 0.05
    assert (fit.mask & (which == 0)).sum() == fit.mask.sum(), r["person_selection"]
    recall = (fit.mask & (which == 0) & above).sum() / ((which == 0) & above).sum()
    assert recall > 0.93, r["person_selection"]
    # the floor gives up: the camera's 5 degree pitch is found, and the body stands upright
    floor = r["person_selection"]["floor"]
    assert floor["tilt_deg"] == pytest.approx(5.0, abs=0.3) and "floor" in r["up"]["decided_by"]
    assert r["height_m"] == pytest.approx(HEIGHT, abs=0.08)  # less the 5 cm above the floor that goes with it
    world_up = cam.pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # in camera axes
    assert np.degrees(np.arccos((fit.to_ours[:3, :3] @ world_up)[2])) < 0.5
    assert np.degrees(np.arccos((load_depth(tmp_path / "frame.pcd", box=box, up="-y").to_ours[:3, :3]
                                 @ world_up)[2])) == pytest.approx(5.0, abs=0.01)  # the image's up leans
    # seen from behind: the same frame, the person facing away, the camera behind them
    away = load_depth(tmp_path / "frame.pcd", box=box, facing="away")
    assert away.camera.pose[1, 3] > 0 > fit.camera.pose[1, 3] and "away" in away.report["facing"]["decided_by"]


def test_an_unorganised_pcd_is_a_scan(tmp_path, body):
    v, f = body
    write_pcd(tmp_path / "scan.pcd", (v * 100.0)[:, [0, 2, 1]].astype(np.float32), "ascii")  # cm, Y up
    scan = load_scan(tmp_path / "scan.pcd")
    assert scan.report["units"]["height_m"] == pytest.approx(HEIGHT, abs=0.02)


def test_bad_frames_name_the_file_and_the_fix(tmp_path, frame):
    points, which = frame
    write_pcd(tmp_path / "moved.pcd", points[..., [0, 2, 1]], "binary")  # axes swapped: no pinhole fits
    with pytest.raises(FitInputError, match="moved.pcd.*miss one pinhole camera"):
        load_depth(tmp_path / "moved.pcd", box=(10, 10, 100, 100))
    (tmp_path / "noz.pcd").write_bytes(b"VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\n"
                                       b"HEIGHT 1\nPOINTS 1\nDATA ascii\n1 2\n")
    with pytest.raises(FitInputError, match="noz.pcd: no z field"):
        load_scan(tmp_path / "noz.pcd")
    write_pcd(tmp_path / "frame.pcd", points, "binary")
    with pytest.raises(FitInputError, match="frame.pcd: the box .* covers 0x"):
        load_depth(tmp_path / "frame.pcd", box=(500, 10, 600, 100))
    with pytest.raises(FitInputError, match="facing='left'"):
        load_depth(tmp_path / "frame.pcd", box=box_of(which, 0, 8), facing="left")
    from PIL import Image

    Image.fromarray(np.zeros((4, 4), np.uint16)).save(tmp_path / "depth.png")
    with pytest.raises(FitInputError, match="depth.png: a depth image needs its camera"):
        load_depth(tmp_path / "depth.png")
