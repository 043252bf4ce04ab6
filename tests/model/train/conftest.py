"""Shared tiny real data (Anny bodies, box-mesh garments; ~10-20 s once per session) and one
torch thread (tiny networks on a shared machine: extra OpenMP threads mostly wait)."""
from __future__ import annotations

import pytest

import torch
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def demo():
    """(data, meshes): 2 identities, 2 garments, 2 shapes, 1 pose per triple."""
    from pipeline.training.demo_data import DemoDataConfig, make_demo_data

    return make_demo_data(DemoDataConfig(identities=2, shapes=2, poses_per_body=1,
                                         sdf_points=30000, udf_points=30000, pose_points=2000))
