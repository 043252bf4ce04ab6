"""No network during model load and evaluation; light modules import without torch; previews."""
from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from model.body import anny_data, poses


@pytest.fixture
def no_network(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError(f"network access attempted: {args!r}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket.socket, "connect_ex", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)


def test_model_load_and_forward_do_not_touch_the_network(no_network):
    from model.body import BodyModel

    anny_data.load_body_data.cache_clear()  # really go through anny's loading again
    body = BodyModel()
    out = body(np.full((2, 6), 0.5), None, poses.random_pose(np.random.default_rng(0), 2))
    assert out.vertices.shape == (2, 13718, 3)


@pytest.mark.slow
def test_first_build_is_offline_and_cached(no_network, tmp_path):
    """The ~1.5 min, ~1 GB first build, into an empty cache, with sockets disabled."""
    from model.body import BodyModel

    try:
        start = time.perf_counter()
        BodyModel(cache_dir=tmp_path)
        first = time.perf_counter() - start
        anny_data.load_body_data.cache_clear()
        start = time.perf_counter()
        BodyModel(cache_dir=tmp_path)
        assert time.perf_counter() - start < first / 5  # the second load reads the cache
    finally:
        anny_data.load_body_data.cache_clear()
        shutil.rmtree(tmp_path, ignore_errors=True)  # ~1 GB: do not leave it to pytest


def test_light_modules_import_without_torch_or_anny():
    code = ("import sys; import model.body.spaces, model.body.poses, model.body.bvh, "
            "model.body.retarget, model.body.measure, model.body.align, model.body.preview; "
            "assert 'torch' not in sys.modules and 'anny' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=str(anny_data.REPO_ROOT))


def test_preview_png(body, tmp_path):
    from PIL import Image

    from model.body.preview import render_front_side_png

    out = body(np.full((1, 6), 0.5), None, poses.named_pose("walk")[None])
    start = time.perf_counter()
    path = render_front_side_png(out.vertices[0].numpy(), body.faces, tmp_path / "b.png")
    assert time.perf_counter() - start < 2.0
    image = np.asarray(Image.open(path))
    assert image.shape == (512, 768, 3)
    half = image.shape[1] // 2
    for view in (image[:, :half], image[:, half:]):
        body_pixels = (view != 255).any(-1).mean()
        assert 0.05 < body_pixels < 0.6  # a figure in each view, not an empty or full frame
