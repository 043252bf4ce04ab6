"""Parsing maps as image-fit inputs: the real Anny mean body rendered by a pinhole camera, its
pixels labelled as a LIP parser labels a person in a T-shirt (torso and upper arms: upper
clothes; face, forearms, legs: skin; the top of the head: hair), written as the palette PNG a
parser writes, read back through each label set; the weak-perspective camera; the refusals."""
from __future__ import annotations

import numpy as np
import pytest

from model.fit.camera import render_faces
from model.fit.inputs import Camera, FitInputError
from model.fit.parsing import ADULT_HEIGHT_M, BACKGROUND, GARMENT, LABEL_SETS, OTHER, SKIN, load_parsing
from tests.model.fit.test_inputs import CAM_POS, CAM_R, K, SIZE, body  # noqa: F401 (a fixture)

LIP = {name: k for k, name in enumerate(LABEL_SETS["lip"])}


@pytest.fixture(scope="module")
def parsing_png(body, tmp_path_factory):
    """(path of a LIP palette PNG, the LIP label of each pixel (H, W))."""
    from PIL import Image

    v, f = body
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = CAM_R.T, CAM_POS
    face = render_faces(v, f, Camera(pose=pose, intrinsics=K, size=SIZE))
    centre = v[f].mean(1)  # (F, 3) each face's centre, our frame (Z up, soles at the bottom)
    z = (centre[:, 2] - v[:, 2].min()) / (v[:, 2].max() - v[:, 2].min())  # 0 soles .. 1 crown
    side = np.abs(centre[:, 0])
    label = np.where(z > 0.93, LIP["hair"], LIP["face"])
    label = np.where((z > 0.5) & (z <= 0.82) & (side < 0.25), LIP["upper-clothes"], label)
    label = np.where((z <= 0.82) & (side >= 0.25), np.where(centre[:, 0] > 0, LIP["left-arm"], LIP["right-arm"]), label)
    label = np.where(z <= 0.5, np.where(centre[:, 0] > 0, LIP["left-leg"], LIP["right-leg"]), label)
    pixels = np.where(face >= 0, label[np.maximum(face, 0)], LIP["background"]).astype(np.uint8)
    path = tmp_path_factory.mktemp("parsing") / "person.png"
    image = Image.fromarray(pixels, mode="P")
    image.putpalette(np.random.default_rng(0).integers(0, 255, 768).astype(np.uint8).tolist())
    image.save(path)
    return path, pixels


def test_a_lip_map_reads_into_skin_garment_and_other(parsing_png):
    path, pixels = parsing_png
    parsed = load_parsing(path, labels="lip", intrinsics=K)
    assert parsed.parts.shape == pixels.shape and parsed.intrinsics == K and parsed.distance_guess is None
    np.testing.assert_array_equal(parsed.silhouette(GARMENT), pixels == LIP["upper-clothes"])
    np.testing.assert_array_equal(parsed.silhouette(OTHER), pixels == LIP["hair"])
    skin = np.isin(pixels, [LIP[k] for k in ("face", "left-arm", "right-arm", "left-leg", "right-leg")])
    np.testing.assert_array_equal(parsed.silhouette(SKIN), skin)
    np.testing.assert_array_equal(parsed.silhouette(), pixels != 0)
    r = parsed.report
    assert r["pixels"]["garment"] == (pixels == LIP["upper-clothes"]).sum() > 500 and r["pixels"]["skin"] > 500
    assert r["labels"] == "lip" and r["camera"]["decided_by"] == "given"


def test_the_label_sets_differ_where_the_parsers_do(tmp_path):
    from PIL import Image

    a = np.zeros((60, 40), np.uint8)
    a[5:55, 10:30] = 10  # LIP: jumpsuits (a garment); CIHP: torso skin
    Image.fromarray(a, mode="L").save(tmp_path / "ten.png")
    assert (load_parsing(tmp_path / "ten.png", labels="lip").parts == GARMENT).sum() == 1000
    assert (load_parsing(tmp_path / "ten.png", labels="cihp").parts == SKIN).sum() == 1000
    assert (load_parsing(tmp_path / "ten.png", labels="atr").parts == OTHER).sum() == 1000  # ATR 10: right shoe
    assert (load_parsing(tmp_path / "ten.png", labels="mask").parts == OTHER).sum() == 1000
    (tmp_path / "mine.toml").write_text('0 = "background"\n10 = "garment"\n')
    assert (load_parsing(tmp_path / "ten.png", labels=str(tmp_path / "mine.toml")).parts == GARMENT).sum() == 1000


def test_a_weak_perspective_camera_sees_an_adult_at_its_silhouette_height(parsing_png):
    path, pixels = parsing_png
    parsed = load_parsing(path)
    rows = np.nonzero((pixels != 0).any(1))[0]
    fx, fy, cx, cy = parsed.intrinsics
    # an adult's height at the guessed distance spans the silhouette's rows
    assert fy * ADULT_HEIGHT_M / parsed.distance_guess == pytest.approx(rows[-1] - rows[0] + 1)
    assert (cx, cy) == ((SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2) and parsed.report["camera"]["kind"] == "weak perspective"


def test_bad_parsing_maps_name_the_file_and_the_fix(tmp_path, parsing_png):
    from PIL import Image

    path, pixels = parsing_png
    Image.fromarray(np.zeros((20, 20, 3), np.uint8)).save(tmp_path / "colour.png")
    cases = {
        "colour": (lambda: load_parsing(tmp_path / "colour.png"), "colour.png: an RGB picture"),
        "pascal labels on a lip map": (lambda: load_parsing(path, labels="pascal"), "not in the pascal set"),
        "unknown set": (lambda: load_parsing(path, labels="deeplab"), "--labels 'deeplab'"),
        "bad mapping": (lambda: load_parsing(path, labels=str(_toml(tmp_path, '0 = "sky"'))), "entry 0 = 'sky'"),
        "no person": (lambda: load_parsing(_png(tmp_path / "empty.png", np.zeros((30, 30), np.uint8))),
                      "0 person pixels"),
        "cx outside": (lambda: load_parsing(path, intrinsics=(280, 280, 900, 120)), "outside the 320x240 image"),
    }
    for name, (call, words) in cases.items():
        with pytest.raises(FitInputError) as info:
            call()
        assert words in str(info.value), (name, str(info.value))
    assert BACKGROUND == 0


def _toml(tmp_path, text):
    (tmp_path / "map.toml").write_text(text)
    return tmp_path / "map.toml"


def _png(path, array):
    from PIL import Image

    Image.fromarray(array, mode="L").save(path)
    return path


def test_a_clothed_record_renders_into_the_parsing_a_perfect_parser_gives(tmp_path, body):
    """The real body with a real garment-like shell (the torso's skin pushed out 2 cm along its
    normals) renders into skin and garment where each is nearer; written as LIP and as ATR maps,
    both read back into the same parts."""
    from PIL import Image

    from core.mesh import vertex_normals
    from model.fit.parsing import parts_as_labels, render_parts

    v, f = body
    z = (v[:, 2] - v[:, 2].min()) / (v[:, 2].max() - v[:, 2].min())
    torso = np.nonzero(((z[f] > 0.5) & (z[f] < 0.8) & (np.abs(v[f][..., 0]) < 0.2)).all(1))[0]
    shell = v + 0.02 * vertex_normals(v, f)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = CAM_R.T, CAM_POS
    parts = render_parts((v, f), (shell, f[torso]), Camera(pose=pose, intrinsics=K, size=SIZE))
    person = render_faces(v, f, Camera(pose=pose, intrinsics=K, size=SIZE)) >= 0
    assert (parts == GARMENT).sum() > 1000 and (parts == SKIN).sum() > 1000
    assert ((parts != BACKGROUND) >= person).all()  # the shell only adds to the silhouette
    for labels, garment in (("lip", "coat"), ("atr", "upper-clothes")):
        Image.fromarray(parts_as_labels(parts, labels, garment), mode="L").save(tmp_path / f"{labels}.png")
        np.testing.assert_array_equal(load_parsing(tmp_path / f"{labels}.png", labels=labels).parts, parts)
    with pytest.raises(ValueError, match="'face' is not a garment class"):
        parts_as_labels(parts, "lip", "face")
