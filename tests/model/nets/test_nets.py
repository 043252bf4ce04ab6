"""Networks: shapes, encodings, the SIREN's modulation path, kinematics against model.body,
identity at initialisation, configs as JSON."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.config import build_config, config_to_data
from model.nets import (ClothingConfig, EncodingConfig, FourSpaceModel, IdentityConfig, IdentitySDF, MLPConfig,
                        ModelConfig, PoseConfig, ShapeConfig, SkinningConfig)
from model.nets.encoding import PositionalEncoding
from model.nets.kinematics import axis_angle_to_matrix, joint_transforms, skin


def tiny_model(n_id: int = 2, n_g: int = 2) -> FourSpaceModel:
    mlp = MLPConfig(hidden=16, layers=3, skips=(1,), encoding=EncodingConfig(frequencies=2))
    cfg = ModelConfig(identity=IdentityConfig(code_dim=4, hidden=16, layers=2, mapping_hidden=8),
                      clothing=ClothingConfig(code_dim=4, hidden=16, blocks=2),
                      shape=ShapeConfig(mlp=mlp), pose=PoseConfig(mlp=mlp), skinning=SkinningConfig(mlp=mlp))
    torch.manual_seed(0)
    return FourSpaceModel(cfg, [f"i{k}" for k in range(n_id)], [f"g{k}" for k in range(n_g)])


def test_positional_encoding_is_63_d():
    enc = PositionalEncoding(EncodingConfig())
    out = enc(torch.zeros(2, 5, 3))
    assert out.shape == (2, 5, 63) and enc.out_features == 63


def test_default_sizes_follow_the_paper():
    m = FourSpaceModel(ModelConfig(), ["a"], ["b"])
    assert len(m.identity.linears) == 5 and m.identity.linears[0].out_features == 512
    assert m.identity.omegas[0] == 30.0
    assert len(m.clothing.first) == 5 and m.clothing.inp.out_features == 512
    assert len(m.shape.net.linears) == 8 and m.shape.net.linears[4].in_features == 256 + 63 + 6
    assert m.skinning.net.out.out_features == 20


def test_output_shapes_and_ranges():
    m = tiny_model()
    x = torch.randn(2, 7, 3) * 0.3
    z_i, z_c = m.codes(torch.tensor([0, 1]), torch.tensor([1, 0]))
    assert m.body_sdf(x, z_i).shape == (2, 7)
    u = m.garment_udf(x, z_c)
    assert u.shape == (2, 7) and bool((u > 0).all() and (u < 0.1).all())
    w = m.skinning(x)
    assert torch.allclose(w.sum(-1), torch.ones(2, 7), atol=1e-6)


def test_every_layer_modulation_reaches_the_output():
    """Changing only the first layer's FiLM modulation changes the SDF: each modulated
    activation is fed forward (the released code drops it)."""
    net = IdentitySDF(IdentityConfig(code_dim=4, hidden=16, layers=3, mapping_hidden=8))
    x, z = torch.randn(1, 9, 3) * 0.3, torch.zeros(1, 4)
    base_scale, base_shift = net.modulations(z)
    for layer in range(3):
        shift = base_shift.clone()
        shift[:, layer] += 0.3
        net.modulations = lambda code, s=shift: (base_scale, s)
        changed = net(x, z)
        del net.modulations
        assert not torch.allclose(changed, net(x, z)), f"layer {layer} modulation has no effect"


def test_deformation_starts_as_identity_and_lbs_at_rest():
    m = tiny_model()
    x = torch.randn(1, 11, 3) * 0.3
    z_i, z_c = m.codes(torch.tensor([0]), torch.tensor([0]))
    out = m.deform(x, z_i, z_c, torch.rand(1, 6), torch.zeros(1, 20, 3), torch.randn(1, 20, 3))
    assert torch.allclose(out["x_p"], x, atol=1e-6)


def test_shape_field_is_zero_at_the_mean_shape():
    m = tiny_model()
    with torch.no_grad():
        for p in m.shape.parameters():
            p.add_(torch.randn_like(p))
    x = torch.randn(1, 20, 3)
    assert torch.equal(m.shape(x, torch.full((1, 6), 0.5)), torch.zeros_like(x))
    assert m.shape(x, torch.full((1, 6), 0.9)).abs().max() > 0


def test_kinematics_match_the_body_model():
    from model.body import lbs, poses, spaces

    rng = np.random.default_rng(3)
    theta = torch.as_tensor(poses.random_pose(rng, 3), dtype=torch.float64)
    joints = torch.as_tensor(spaces.MEAN_REST_JOINTS[None].repeat(3, 0), dtype=torch.float64)
    assert torch.allclose(axis_angle_to_matrix(theta), lbs.axis_angle_to_matrix(theta), atol=1e-12)
    _, ref = lbs.forward_kinematics(lbs.axis_angle_to_matrix(theta), joints, spaces.JOINT_PARENTS)
    mine = joint_transforms(theta, joints)
    assert torch.allclose(mine, ref, atol=1e-12)
    pts = torch.randn(3, 50, 3, dtype=torch.float64)
    w = torch.softmax(torch.randn(3, 50, 20, dtype=torch.float64), -1)
    assert torch.allclose(skin(pts, w, mine), lbs.lbs(pts, w, ref), atol=1e-12)
    tiny = torch.full((1, 3), 1e-9, dtype=torch.float64)
    assert torch.allclose(axis_angle_to_matrix(tiny), lbs.axis_angle_to_matrix(tiny), atol=1e-15)


def test_clothing_code_never_touches_the_body_sdf():
    m = tiny_model()
    x = torch.randn(1, 13, 3) * 0.3
    z_i = m.identity_codes(torch.tensor([0]))
    before = m.body_sdf(x, z_i).detach().clone()
    with torch.no_grad():
        m.garment_codes.codes.add_(torch.randn_like(m.garment_codes.codes))
    assert torch.equal(before, m.body_sdf(x, z_i))


def test_config_json_round_trip_and_typos():
    cfg = tiny_model().cfg
    assert build_config(ModelConfig, config_to_data(cfg)) == cfg
    with pytest.raises(ValueError, match="unknown key"):
        build_config(ModelConfig, {"identty": {}})
    with pytest.raises(ValueError, match="identity_code_dim"):
        ModelConfig(clothing=ClothingConfig(identity_code_dim=3))
