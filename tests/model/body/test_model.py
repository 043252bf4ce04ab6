"""BodyModel: topology facts, agreement with anny's own skinning, shapes, gradients, devices."""
from __future__ import annotations

import numpy as np
import pytest
import roma
import torch

from model.body import anny_data, spaces
from model.body.spaces import IDENTITY_LABELS, POSE_JOINTS


def test_topology_facts(body):
    assert body.n_vertices == 13718
    assert body.faces.shape == (27420, 3) and body.faces.dtype == np.int64
    assert len(body.bone_labels) == 104
    assert body.skin_weights.shape == (13718, len(POSE_JOINTS))


def test_skin_weights_are_convex(body):
    w = body.skin_weights.double()
    assert (w >= 0).all()
    assert torch.allclose(w.sum(1), torch.ones(len(w), dtype=w.dtype), atol=1e-6)


def test_our_joint_tree_follows_annys(body):
    # Each pose joint's parent must be an Anny ancestor of its bone (the folding relies on it).
    m = anny_data.build_anny(anny_data.default_cache_dir())
    labels, parents = list(m.bone_labels), list(m.bone_parents)
    for name, parent in zip(POSE_JOINTS, spaces.JOINT_PARENTS):
        if parent < 0:
            continue
        b, target = labels.index(spaces.JOINT_ANNY_BONES[name]), labels.index(
            spaces.JOINT_ANNY_BONES[POSE_JOINTS[parent]])
        while b >= 0 and b != target:
            b = parents[b]
        assert b == target, name


def test_matches_anny_forward_kinematics_and_skinning(body64, rng):
    # Pose anny's full 104-bone rig with world orientations derived from our pose: our
    # 20-joint FK + folded weights must reproduce its vertices.
    m = anny_data.build_anny(anny_data.default_cache_dir())
    n = 2
    beta_s = rng.uniform(0, 1, (n, 6))
    beta_i = rng.uniform(-1, 1, (n, len(IDENTITY_LABELS)))
    theta = rng.normal(0, 0.4, (n, len(POSE_JOINTS), 3))
    ours = body64(beta_s, beta_i, theta)
    local = {a: torch.tensor(beta_i[:, k]) for k, name in enumerate(IDENTITY_LABELS)
             for a in spaces.IDENTITY_ANNY_LABELS[name]}
    pheno = torch.tensor(beta_s)
    coeffs = m._get_phenotype_blendshape_coefficients(
        pheno, m._parse_parameter_kwargs(local, m.local_change_labels, 0.0, "local"),
        torch.zeros(n, 0, dtype=torch.float64))
    rest = m.get_rest_model(coeffs)
    g = roma.rotvec_to_rotmat(torch.tensor(theta))
    world = []
    for j, p in enumerate(spaces.JOINT_PARENTS):
        world.append(g[:, j] if p < 0 else world[p] @ g[:, j])
    world = torch.stack(world, 1)[:, torch.as_tensor(body64.bone_to_joint)]
    delta = torch.eye(4, dtype=torch.float64).repeat(n, len(m.bone_labels), 1, 1)
    delta[..., :3, :3] = world @ rest["rest_bone_poses"][..., :3, :3]
    delta[:, 0, :3, 3] = rest["rest_bone_heads"][:, 0]
    theirs = m(pose_parameters=delta, phenotype_kwargs=pheno, local_changes_kwargs=local,
               pose_parameterization="world-orient")
    assert (theirs["rest_vertices"] - ours.rest_vertices).abs().max() < 1e-9
    assert (theirs["vertices"] - ours.vertices).abs().max() < 1e-9


def test_mean_rest_joints_table_matches_model(mean_rest):
    _, joints = mean_rest
    assert np.abs(joints - spaces.MEAN_REST_JOINTS).max() < 1e-3


def test_rest_is_zero_pose_and_shapes(body):
    beta_s = np.full((3, 6), 0.5)
    out = body.rest(beta_s)
    assert out.vertices.shape == (3, 13718, 3) and out.joints.shape == (3, len(POSE_JOINTS), 3)
    assert torch.equal(out.vertices, out.rest_vertices)
    assert out.transforms.shape == (3, len(POSE_JOINTS), 4, 4)


def test_batch_broadcast_and_batched_equals_single(body, rng):
    theta = rng.normal(0, 0.3, (4, len(POSE_JOINTS), 3))
    beta_s = rng.uniform(0, 1, (1, 6))
    batched = body(beta_s, None, theta)
    single = body(beta_s, None, theta[2:3])
    assert batched.vertices.shape[0] == 4
    assert torch.allclose(batched.vertices[2], single.vertices[0], atol=1e-6)


def test_translation_moves_everything(body):
    beta_s = np.full((1, 6), 0.5)
    a = body(beta_s)
    b = body(beta_s, transl=np.array([[0.1, -0.2, 0.3]]))
    shift = torch.tensor([0.1, -0.2, 0.3])
    assert torch.allclose(b.vertices - a.vertices, shift.expand_as(a.vertices), atol=1e-6)
    assert torch.allclose(b.joints - a.joints, shift.expand_as(a.joints), atol=1e-6)


def test_same_inputs_give_identical_bodies(body, rng):
    beta_s = rng.uniform(0, 1, (2, 6))
    theta = rng.normal(0, 0.3, (2, len(POSE_JOINTS), 3))
    assert torch.equal(body(beta_s, None, theta).vertices, body(beta_s, None, theta).vertices)


def test_differentiable_in_every_space(body64):
    beta_s = torch.full((1, 6), 0.4, dtype=torch.float64, requires_grad=True)
    beta_i = torch.full((1, len(IDENTITY_LABELS)), 0.1, dtype=torch.float64, requires_grad=True)
    theta = torch.full((1, len(POSE_JOINTS), 3), 0.1, dtype=torch.float64, requires_grad=True)
    out = body64(beta_s, beta_i, theta)
    (out.vertices.square().sum() + out.joints.sum()).backward()
    for grad in (beta_s.grad, beta_i.grad, theta.grad):
        assert grad is not None and torch.isfinite(grad).all() and grad.abs().sum() > 0


def test_height_phenotype_makes_taller_bodies(body):
    h = np.linspace(0.0, 1.0, 5)
    beta_s = np.full((5, 6), 0.5)
    beta_s[:, spaces.SHAPE_LABELS.index("height")] = h
    v = body.rest(beta_s).vertices
    extent = (v[..., 2].amax(1) - v[..., 2].amin(1)).numpy()
    assert np.all(np.diff(extent) > 0.01)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu(body, rng):
    from model.body import BodyModel

    gpu = BodyModel(device="cuda")
    beta_s = rng.uniform(0, 1, (4, 6))
    theta = rng.normal(0, 0.3, (4, len(POSE_JOINTS), 3))
    a = body(beta_s, None, theta).vertices
    b = gpu(beta_s, None, theta).vertices.cpu()
    assert (a - b).abs().max() < 1e-4
