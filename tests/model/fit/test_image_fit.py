"""Image fits' input and objective, on the real Anny mean body in a torso shell 2 cm out (a
T-shirt's silhouette), rendered by a pinhole camera into the parsing a perfect parser gives:
- `load_image` places its camera so that the person stands where a fit starts;
- the silhouette objective is least at the true placement, and its gradient moves a displaced
  body back, in the image plane only;
- the metrics and the overlay of a fit; the refusals;
- the refinement toward the silhouettes moves a displaced fit back, in the image plane only.
The whole fit through the CLI: tests/model/train/test_cli.py."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from model.fit.camera import project
from model.fit.image import image_metrics, load_image, overlay_png
from model.fit.image_terms import GARMENT_LABEL, SKIN_LABEL, ImageTerms
from model.fit.inputs import SOLE_Z, Camera, FitInputError
from model.fit.parsing import parts_as_labels, render_parts
from tests.model.fit.test_inputs import body  # noqa: F401 (a fixture)

SIZE, K = (240, 320), (400.0, 400.0, 119.5, 159.5)


def _camera(distance: float = 3.0) -> Camera:
    """A level camera `distance` in front of the body (on our -Y), looking at its middle."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera x, y, z -> ours X, -Z, +Y
    pose[:3, 3] = [0.0, -distance, 0.0]
    return Camera(pose=pose, intrinsics=K, size=SIZE)


@pytest.fixture(scope="module")
def dressed(body):
    """(body mesh, garment mesh: the torso 2 cm out along the normals, the parts a camera sees)."""
    from core.mesh import vertex_normals

    v, f = body
    z = (v[:, 2] - v[:, 2].min()) / np.ptp(v[:, 2])
    keep = (z > 0.5) & (z < 0.8) & (np.abs(v[:, 0]) < 0.22)
    tf = f[keep[f].all(1)]
    used, inverse = np.unique(tf, return_inverse=True)
    garment = (v[used] + 0.02 * vertex_normals(v, f)[used], inverse.reshape(-1, 3))
    parts = render_parts((v, f), garment, _camera())
    return (v, f), garment, parts


@pytest.fixture(scope="module")
def parsing_png(dressed, tmp_path_factory):
    from PIL import Image

    path = tmp_path_factory.mktemp("image") / "parsing.png"
    Image.fromarray(parts_as_labels(dressed[2], "lip")).save(path)
    return path


def test_the_camera_puts_the_person_where_a_fit_starts(parsing_png, dressed):
    data = load_image(None, parsing_png, labels="lip", intrinsics=K)
    parts = dressed[2]
    rows, cols = np.nonzero(parts != 0)
    u, v, z = project(np.array([[0.0, 0.0, SOLE_Z]]), data.camera)  # the soles' point under the start
    assert u[0] == pytest.approx(np.median(cols), abs=1e-6) and v[0] == pytest.approx(rows.max(), abs=1e-6)
    height = rows.max() - rows.min() + 1  # the silhouette is 1.7 m tall at that distance
    assert z[0] == pytest.approx(K[1] * 1.7 / height)
    assert data.report["distance_m"]["value"] == pytest.approx(z[0], abs=1e-4)
    # the camera looks along our +Y, image up is our +Z
    np.testing.assert_allclose(data.camera.pose[:3, 2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(data.camera.pose[:3, 1], [0, 0, -1], atol=1e-12)
    away = load_image(None, parsing_png, labels="lip", intrinsics=K, facing="away")
    np.testing.assert_allclose(away.camera.pose[:3, 2], [0, -1, 0], atol=1e-12)
    assert data.source == "image" and len(data.points) == 0 and (data.parts == parts).all()
    weak = load_image(None, parsing_png, labels="lip")
    assert weak.report["distance_m"]["value"] == 10.0 and weak.report["camera"]["kind"] == "weak perspective"


def _terms_and_samples(dressed, parsing_png, count: int = 4000):
    """The image's terms in the input's frame, and the true body and garment surface samples
    moved into that frame (the input's camera sees them as the rendering camera did)."""
    from core.mesh import sample_surface, surface_points

    data = load_image(None, parsing_png, labels="lip", intrinsics=K)
    rng = np.random.default_rng(0)
    pts, labels = [], []
    for mesh, label in ((dressed[0], SKIN_LABEL), (dressed[1], GARMENT_LABEL)):
        p = surface_points(*mesh, *sample_surface(*mesh, count, rng))
        pts.append(p)
        labels.append(np.full(len(p), label))
    world = np.concatenate(pts)
    # ours (rendering frame) -> camera -> the input's frame
    true_cam, cam = _camera(), data.camera
    pc = (world - true_cam.pose[:3, 3]) @ true_cam.pose[:3, :3]
    world = pc @ cam.pose[:3, :3].T + cam.pose[:3, 3]
    return (data, ImageTerms.from_input(data), torch.as_tensor(world, dtype=torch.float32),
            torch.as_tensor(np.concatenate(labels)))


def test_the_silhouette_objective_is_least_at_the_truth_and_pulls_back(dressed, parsing_png):
    data, terms, world, labels = _terms_and_samples(dressed, parsing_png)
    seen = torch.ones(len(world), dtype=torch.bool)
    gen = torch.Generator().manual_seed(0)
    at_truth = float(terms.silhouette_loss(world, labels, seen, by_part=True, generator=gen))
    for shift in ([0.04, 0, 0], [0, 0, -0.04]):  # 4 cm sideways, 4 cm down: both in the image plane
        t = torch.tensor(shift, dtype=torch.float32, requires_grad=True)
        loss = (terms.silhouette_loss(world + t, labels, seen, by_part=True, generator=gen)
                + terms.camera.free_space(world + t))
        (g,) = torch.autograd.grad(loss, t)
        assert float(loss.detach()) > at_truth + 0.005  # metres: the shift is seen
        assert float(g @ t.detach()) > 0  # descending moves it back toward the truth
    # the garment term sees a garment in the wrong place even when the person's silhouette is right
    swapped = torch.where(labels == SKIN_LABEL, GARMENT_LABEL, SKIN_LABEL)
    assert float(terms.silhouette_loss(world, swapped, seen, by_part=True, generator=gen)) > at_truth + 0.02
    assert float(terms.silhouette_loss(world, swapped, seen, by_part=False, generator=gen)) == pytest.approx(
        float(terms.silhouette_loss(world, labels, seen, by_part=False, generator=gen)), rel=0.05)


def test_metrics_and_overlay_of_a_perfect_and_a_displaced_fit(dressed, parsing_png, tmp_path):
    data = load_image(None, parsing_png, labels="lip", intrinsics=K)
    true_cam, cam = _camera(), data.camera
    move = lambda m, dz=0.0: ((m[0] - true_cam.pose[:3, 3]) @ true_cam.pose[:3, :3] @ cam.pose[:3, :3].T  # noqa: E731
                              + cam.pose[:3, 3] + [0, 0, dz], m[1])
    perfect = image_metrics(move(dressed[0]), move(dressed[1]), data)
    assert perfect["iou_skin"] > 0.99 and perfect["iou_garment"] > 0.99 and perfect["silhouette_iou"] > 0.99
    low = image_metrics(move(dressed[0], -0.05), move(dressed[1], -0.05), data)
    assert low["iou_garment"] < 0.9 and low["silhouette_iou"] < 0.97
    path = overlay_png(move(dressed[0], -0.05), move(dressed[1], -0.05), data, tmp_path / "overlay.png")
    from PIL import Image

    with Image.open(path) as im:
        a = np.asarray(im)
    assert a.shape[0] >= 360 and (a == [220, 40, 40]).all(-1).sum() > 100  # the garment's outline drawn


def test_bad_image_inputs_name_the_file_and_the_fix(parsing_png, tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((10, 10, 3), np.uint8)).save(tmp_path / "small.png")
    with pytest.raises(FitInputError, match="small.png: the image is 10 x 10 pixels, its parsing map 240 x 320"):
        load_image(tmp_path / "small.png", parsing_png)
    with pytest.raises(FitInputError, match="facing='left'"):
        load_image(None, parsing_png, facing="left")
    (tmp_path / "bad.jpg").write_bytes(b"not an image")
    with pytest.raises(FitInputError, match="bad.jpg: cannot read the image"):
        load_image(tmp_path / "bad.jpg", parsing_png)
    picture = np.full((SIZE[1], SIZE[0], 3), 200, np.uint8)
    Image.fromarray(picture).save(tmp_path / "photo.png")
    assert (load_image(tmp_path / "photo.png", parsing_png).picture == 200).all()


def test_the_refinement_moves_a_displaced_fit_onto_the_silhouettes_in_the_image_plane(dressed, parsing_png):
    """`refine_meshes` with an image's terms: a fit 3 cm low (the garment's IoU under 0.9) is
    moved back onto the parsing, and no vertex moves along its ray from the camera (an image
    says nothing about depth). With vertices in place of face samples as the silhouette's points
    the skin stayed at 0.89: sparse points sit inside the region they match."""
    from model.fit.refine import RefineConfig, refine_meshes

    data = load_image(None, parsing_png, labels="lip", intrinsics=K)
    true_cam, cam = _camera(), data.camera
    move = lambda m, dz: ((m[0] - true_cam.pose[:3, 3]) @ true_cam.pose[:3, :3] @ cam.pose[:3, :3].T  # noqa: E731
                          + cam.pose[:3, 3] + [0, 0, dz], m[1])
    low_body, low_garment = move(dressed[0], -0.03), move(dressed[1], -0.03)
    before = image_metrics(low_body, low_garment, data)
    rb, rg, report = refine_meshes(low_body, low_garment, data.points, RefineConfig(steps=150),
                                   image=ImageTerms.from_input(data))
    after = image_metrics(rb, rg, data)
    assert before["iou_garment"] < 0.9 and before["iou_skin"] < 0.75, before
    # each part's outline reached (the 0.90; 0.96-0.99 measured), not only the person's
    assert min(after.values()) > 0.93, (before, after)
    assert report["steps"] == 150 and report["loss_last"] < report["loss_first"]
    ray = low_body[0] - cam.pose[:3, 3]
    along = np.einsum("ij,ij->i", rb[0] - low_body[0], ray / np.linalg.norm(ray, axis=1, keepdims=True))
    assert np.abs(along).max() < 1e-4 and np.linalg.norm(rb[0] - low_body[0], axis=1).max() > 0.01
