"""Loss terms of each training stage (pure functions of the model, a batch and the stage config).

Each returns {term: scalar tensor} of *unweighted* terms; ``weighted_total`` applies the
config's documented weights. Batches follow ``model.train.data`` with a leading batch axis B.
"""
from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable

import torch

from model.nets.model import FourSpaceModel
from model.train.config import ClothingStage, IdentityStage, PoseStage, ShapeStage, SkinningStage


def spatial_gradient(value: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """d value / d x (B, N, 3) with a graph, so losses on it train the network."""
    (g,) = torch.autograd.grad(value.sum(), x, create_graph=True)
    return g.float()


def identity_terms(model: FourSpaceModel, batch: dict, cfg: IdentityStage) -> dict[str, torch.Tensor]:
    """sdf (L1, clamped), eikonal, normal (if normals given) and latent terms."""
    # 1. SDF at the samples, with its spatial gradient.
    z = model.identity_codes(batch["object"])
    if cfg.analytic_gradient:
        f, grad = model.identity.value_and_gradient(batch["points"], z)
    else:
        x = batch["points"].requires_grad_(True)
        f = model.body_sdf(x, z).float()
        grad = spatial_gradient(f, x)
    c = cfg.sdf_clamp
    terms = {"sdf": (f.clamp(-c, c) - batch["sdf"].clamp(-c, c)).abs().mean(),
             # 2. A distance field has unit gradients.
             "eikonal": ((grad.norm(dim=-1) - 1.0) ** 2).mean(),
             "latent": (z.float() ** 2).sum(-1).mean()}
    if "normals" in batch:
        # 3. ... pointing along the true SDF gradient.
        cos = torch.nn.functional.cosine_similarity(grad, batch["normals"], dim=-1, eps=1e-8)
        terms["normal"] = (1.0 - cos).mean()
    return terms


def clothing_terms(model: FourSpaceModel, batch: dict, cfg: ClothingStage) -> dict[str, torch.Tensor]:
    """udf (L1), grad (squared error where the target gradient exists) and latent terms."""
    z_c = model.garment_codes(batch["object"])
    z_i = model.identity_codes(batch["identity"]).detach() if model.cfg.clothing.identity_code_dim else None
    wants_grad = cfg.grad_weight > 0  # the gradient is most of a step's cost: skip it when unused
    if wants_grad and cfg.analytic_gradient:
        f, grad = model.clothing.value_and_gradient(batch["points"], z_c, z_i)
    else:
        x = batch["points"].requires_grad_(wants_grad)
        f = model.garment_udf(x, z_c, z_i).float()
        grad = spatial_gradient(f, x) if wants_grad else None
    terms = {"udf": (f - batch["udf"]).abs().mean(), "latent": (z_c.float() ** 2).sum(-1).mean()}
    if grad is not None:
        mask = ((batch["udf"] > cfg.grad_min) & (batch["udf"] < cfg.grad_max)).float()
        grad_err = ((grad - batch["grad"]) ** 2).sum(-1)
        terms["grad"] = (grad_err * mask).sum() / mask.sum().clamp_min(1.0)
    return terms


def shape_terms(model: FourSpaceModel, batch: dict, cfg: ShapeStage) -> dict[str, torch.Tensor]:
    """points: mean Euclidean error (m) of x + dx_s(x, beta_s)."""
    x = batch["points_mean"]
    pred = x + model.shape(x, batch["beta_s"]).float()
    return {"points": (pred - batch["points_shaped"]).norm(dim=-1).mean()}


def skinning_terms(model: FourSpaceModel, batch: dict, cfg: SkinningStage) -> dict[str, torch.Tensor]:
    """weights: KL(w || W(x)) = sum over joints of w log(w / W(x)), mean over points (0 when the
    predicted weights are the targets). Not the L1 |W(x) - w|: through the softmax its gradient
    vanishes for joints the prediction has given up on, and the demo's skinning field settled on
    the pelvis for the whole body (feet weighted 0.93 pelvis; L1 error 0.81 of 2) where KL, from
    the same start and steps, learns the limbs."""
    log_p = model.skinning.log_weights(batch["points"])
    target = batch["weights"].float()
    return {"weights": (target * (torch.log(target.clamp_min(1e-12)) - log_p)).sum(-1).mean()}


def _nearest(query: torch.Tensor, cloud: torch.Tensor) -> torch.Tensor:
    """(B, M) distance from each query (B, M, 3) to its nearest cloud point (B, K, 3)."""
    return torch.cdist(query.float(), cloud.float()).min(-1).values


def pose_terms(model: FourSpaceModel, batch: dict, cfg: PoseStage) -> dict[str, torch.Tensor]:
    """landmark, displacement, collision and, where the batch has them, udf_consistency (canonical
    queries), unposed (reverse-LBS targets) and posed_udf (posed queries) terms."""
    z_i, z_c = (z.detach() for z in model.codes(batch["identity"], batch["garment"]))
    args = (z_i, z_c, batch["beta_s"], batch["theta"], batch["rest_joints"])
    # 1. Correspondences: posed canonical points against their posed positions.
    out = model.deform(batch["x_c"], *args)
    terms = {"landmark": (out["x_p"] - batch["x_p"]).norm(dim=-1).mean(),
             "displacement": out["dx_p"].float().abs().sum(-1).mean()}
    # 2. Collision: displaced garment points stay outside the (frozen) body SDF.
    mask = batch["garment_mask"].float()
    f = model.body_sdf(out["x_d"], z_i).float()
    terms["collision"] = (torch.relu(cfg.collision_eps - f) * mask).sum() / mask.sum().clamp_min(1.0)
    # 3. UDF consistency: a query's distance to the garment survives the deformation.
    if "udf_points" in batch:
        posed_q = model.deform(batch["udf_points"], *args)["x_p"]
        terms["udf_consistency"] = (_nearest(posed_q, batch["surface_p"]) - batch["udf"]).abs().mean()
    # 4. The unposed drape (canon's reverse LBS of the simulated pose): the pose's folds before
    # skinning, a direct target for x_s that LBS cannot blur.
    if "x_u" in batch:
        terms["unposed"] = (out["x_s"] - batch["x_u"]).norm(dim=-1).mean()
    # 5. Posed distances: posed-space queries keep their exact distance (from the shards) to the
    # posed clothed body, here the deformed canonical points (near the surface only, where the
    # cloud's spacing is small against the distance).
    if "query_p" in batch:
        near = (batch["query_udf"] < cfg.posed_udf_max).float()
        err = (_nearest(batch["query_p"], out["x_p"]) - batch["query_udf"]).abs()
        terms["posed_udf"] = (err * near).sum() / near.sum().clamp_min(1.0)
    return terms


TERMS = {"identity": identity_terms, "clothing": clothing_terms, "shape": shape_terms,
         "skinning": skinning_terms, "pose": pose_terms}

# term name -> config field holding its weight, per stage
WEIGHTS = {
    "identity": {"sdf": "sdf_weight", "eikonal": "eikonal_weight", "normal": "normal_weight",
                 "latent": "latent_weight"},
    "clothing": {"udf": "udf_weight", "grad": "grad_weight", "latent": "latent_weight"},
    "shape": {"points": "points_weight"},
    "skinning": {"weights": "weights_weight"},
    "pose": {"landmark": "landmark_weight", "displacement": "displacement_weight",
             "collision": "collision_weight", "udf_consistency": "udf_consistency_weight",
             "unposed": "unposed_weight", "posed_udf": "posed_udf_weight"},
}


def weighted_total(stage: str, terms: dict[str, torch.Tensor], cfg) -> torch.Tensor:
    """sum_t weight_t * term_t with the stage config's weights."""
    return sum(getattr(cfg, WEIGHTS[stage][name]) * value for name, value in terms.items())


def uses_double_backward(stage: str, cfg) -> bool:
    """Whether the stage's terms call autograd.grad(create_graph=True) (torch.compile cannot)."""
    if stage == "identity":
        return not cfg.analytic_gradient
    if stage == "clothing":
        return cfg.grad_weight > 0 and not cfg.analytic_gradient
    return False


def stage_loss(stage: str, cfg, *, bf16: bool = False, compiled: bool = False, mode: str = "default"
               ) -> Callable[[FourSpaceModel, dict], tuple[torch.Tensor, dict[str, torch.Tensor]]]:
    """loss(model, batch) -> (weighted total, {term: value}) of one stage.

    bf16: under bf16 autocast (the networks keep their first layers in float32). compiled:
    through torch.compile (dynamic=False: batches keep their shapes; a new shape recompiles),
    unless the stage is forced to the double backward (``uses_double_backward``), which compiled
    graphs cannot differentiate; then eager. A stage's ``analytic_gradient = None`` resolves
    here: analytic when compiled. mode: torch.compile's mode.
    """
    if getattr(cfg, "analytic_gradient", False) is None:  # auto: analytic exactly when compiled
        cfg = dataclasses.replace(cfg, analytic_gradient=compiled)

    def loss(model: FourSpaceModel, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        ctx = torch.autocast(model.device.type, dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
        with ctx:
            terms = TERMS[stage](model, batch, cfg)
            return weighted_total(stage, terms, cfg), terms

    if compiled and not uses_double_backward(stage, cfg):
        return torch.compile(loss, dynamic=False, mode=mode)
    return loss
