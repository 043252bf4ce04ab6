"""Query points drawn on the query device (`pipeline.fields.device_mix`): the counter-based
generator's statistics and determinism, the mixes' layout (that of `mix_points`), area weighting,
the near-surface offsets' spread, and the records of the samplers with ``on_device``."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pipeline.fields import UNIFORM, SdfMix, UdfMix, clothing_udf_samples, device_mix, identity_sdf_samples, mix_points
from pipeline.fields.query import MeshQuery
from tests.pipeline.fields.helpers import check_schema


def _distance(mesh, points: np.ndarray) -> np.ndarray:
    return MeshQuery(mesh.vertices, mesh.faces).closest(torch.as_tensor(points, dtype=torch.float64)).distance.numpy()


def test_uniform_is_a_function_of_seed_stream_and_index():
    n = 200_000
    u = device_mix.uniform(11, 0, n, "cpu")
    assert u.dtype == torch.float64 and (u >= 0).all() and (u < 1).all()
    assert torch.equal(u, device_mix.uniform(11, 0, n, "cpu"))
    assert torch.equal(u[:1000], device_mix.uniform(11, 0, 1000, "cpu"))  # a prefix does not depend on n
    # 4-sigma bounds of the mean (sd 1/sqrt(12 n)) and of the variance (1/12 +- ~1/sqrt(180 n))
    assert abs(float(u.mean()) - 0.5) < 4 / np.sqrt(12 * n)
    assert abs(float(u.var()) - 1 / 12) < 4 / np.sqrt(180 * n)
    hist = torch.histc(u, bins=20, min=0, max=1) / n
    assert (hist - 0.05).abs().max() < 4 * np.sqrt(0.05 * 0.95 / n)
    for other in (device_mix.uniform(11, 1, n, "cpu"), device_mix.uniform(12, 0, n, "cpu")):
        assert abs(float(np.corrcoef(u.numpy(), other.numpy())[0, 1])) < 4 / np.sqrt(n)


def test_normal_moments():
    n = 200_000
    z = device_mix.normal(3, 4, n, "cpu")
    assert torch.isfinite(z).all()
    assert abs(float(z.mean())) < 4 / np.sqrt(n) and abs(float(z.std()) - 1) < 4 / np.sqrt(2 * n)
    assert abs(float((z > 1.959964).double().mean()) - 0.025) < 4 * np.sqrt(0.025 / n)


def test_surface_sampling_is_area_weighted():
    """Two triangles of areas 1 : 3 get a quarter and three quarters of the samples."""
    v = torch.tensor([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 1], [5, 0, 1], [2, 1, 1]], dtype=torch.float64)
    f = torch.tensor([[0, 1, 2], [3, 4, 5]])
    n = 40_000
    face, bary = device_mix.sample_surface(v, f, n, seed=5)
    share = float((face == 0).double().mean())
    assert abs(share - 0.25) < 4 * np.sqrt(0.25 * 0.75 / n)
    assert (bary >= 0).all() and torch.allclose(bary.sum(1), torch.ones(n, dtype=torch.float64))
    # uniform on a triangle: the mean barycentric is the centroid's
    assert (bary.mean(0) - 1 / 3).abs().max() < 0.01


def test_mix_layout_is_mix_points_layout(mean_body):
    mix = SdfMix(surface_count=300, near_counts=(3000, 2000), near_sigmas=(0.004, 0.03), uniform_count=400)
    dq = device_mix.mix_points_on_device(mean_body.vertices, mean_body.faces, mix, seed=9, device="cpu")
    qp = mix_points(mean_body.vertices, mean_body.faces, mix, np.random.default_rng(0))
    assert np.array_equal(dq.group.numpy(), qp.group) and dq.points.shape == (mix.total, 3)
    assert ((dq.face.numpy() == -1) == (qp.face == -1)).all()
    pts, group = dq.points.numpy(), dq.group.numpy()
    # surface points on the surface; near points offset by their sigma (mean |offset| of an
    # isotropic 3-D Gaussian is 1.596 sigma; the surface is locally flat at 4 mm, so the distance
    # to it is about |normal component|: mean 0.798 sigma)
    dist = _distance(mean_body, pts)
    assert dist[group == 0].max() < 1e-9
    assert 0.7 * 0.004 < dist[group == 1].mean() < 0.9 * 0.004
    lo, hi = mean_body.vertices.min(0) - 0.1, mean_body.vertices.max(0) + 0.1
    uni = pts[group == UNIFORM]
    assert (uni >= lo).all() and (uni <= hi).all()
    assert (uni.min(0) < lo + 0.05).all() and (uni.max(0) > hi - 0.05).all()  # fills the box
    again = device_mix.mix_points_on_device(mean_body.vertices, mean_body.faces, mix, seed=9, device="cpu")
    assert torch.equal(dq.points, again.points)
    other = device_mix.mix_points_on_device(mean_body.vertices, mean_body.faces, mix, seed=10, device="cpu")
    assert not torch.equal(dq.points, other.points)


def test_identity_sdf_record_on_device(mean_body):
    mix = SdfMix(surface_count=500, near_counts=(2000, 2000), uniform_count=500)
    rng = np.random.default_rng(1)
    rec = identity_sdf_samples(mean_body.vertices, mean_body.faces, rng, mix, on_device=True)
    check_schema("identity_sdf", rec)
    assert (rec["sdf"][rec["group"] == 0] == 0).all()
    near = rec["group"] == 1
    assert np.abs(rec["sdf"][near]).mean() < 0.01 and (rec["sdf"][near] < 0).mean() > 0.3
    assert (rec["sdf"][rec["group"] == UNIFORM] > 0).mean() > 0.8  # the box is mostly outside the body
    again = identity_sdf_samples(mean_body.vertices, mean_body.faces, np.random.default_rng(1), mix, on_device=True)
    assert all(np.array_equal(rec[k], again[k]) for k in rec)


def test_clothing_udf_record_on_device(mean_body, skirt):
    from pipeline.fields.config import BODY_NEAR

    mix = UdfMix(surface_count=500, near_counts=(500, 500, 100), uniform_count=1000, body_near_count=700)
    rec = clothing_udf_samples(skirt.vertices, skirt.faces, np.random.default_rng(3), mix,
                               body=(mean_body.vertices, mean_body.faces), on_device=True)
    check_schema("clothing_udf", rec)
    assert len(rec["points"]) == mix.total and (rec["group"] == BODY_NEAR).sum() == 700
    on = rec["group"] == 0
    assert (rec["udf"][on] == 0).all() and rec["udf"].max() <= np.float32(0.1)
    assert np.allclose(np.linalg.norm(rec["gradient"], axis=1), 1, atol=1e-4)
    # body-near points sit around the skin: at the body's distance from the skirt, not at it
    body_near = rec["points"][rec["group"] == BODY_NEAR]
    d_body = _distance(mean_body, body_near)
    assert np.median(d_body) < mix.body_near_sigma  # |normal part| of the offset: median 0.67 sigma


@pytest.mark.gpu
def test_the_same_points_on_cuda(mean_body):
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    mix = SdfMix(surface_count=100, near_counts=(1000, 1000), uniform_count=100)
    cpu = device_mix.mix_points_on_device(mean_body.vertices, mean_body.faces, mix, seed=4, device="cpu")
    gpu = device_mix.mix_points_on_device(mean_body.vertices, mean_body.faces, mix, seed=4, device="cuda")
    assert torch.equal(cpu.face, gpu.face.cpu()) and torch.equal(cpu.group, gpu.group.cpu())
    assert (cpu.points - gpu.points.cpu()).abs().max() < 1e-12
