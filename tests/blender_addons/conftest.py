"""The add-on's tests: the extension .zip, built once per test session, and a tiny trained model
for the Model section (real data and training, ~30 s; nothing depends on what runs/ holds)."""
from __future__ import annotations

import pytest

from pipeline.blender.addon_package import build_addon_zip


@pytest.fixture(scope="session")
def addon_zip(tmp_path_factory):
    """The installable extension package, as `nabc blender build-addon` writes it."""
    return build_addon_zip(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory):
    """A model folder (model.safetensors + model.json) trained briefly on tiny real demo data."""
    import dataclasses

    import torch

    from model.train.small import small_train_config
    from model.train.trainer import train
    from pipeline.training.demo_data import DemoDataConfig, make_demo_data

    torch.set_num_threads(1)
    data, _ = make_demo_data(DemoDataConfig(identities=2, shapes=1, poses_per_body=1, sdf_points=20000,
                                            udf_points=20000, pose_points=2000))
    out = tmp_path_factory.mktemp("tiny_model")
    train(dataclasses.replace(small_train_config(scale=0.05), checkpoint_every=10 ** 9), data, out, progress=False)
    return out
