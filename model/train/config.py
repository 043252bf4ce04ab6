"""Training configs: optimisation per stage and the documented loss weights of each stage."""
from __future__ import annotations

from dataclasses import dataclass, field

from model.nets.model import ModelConfig
from model.train.data import STAGES


@dataclass(frozen=True, kw_only=True)
class StageConfig:
    """Optimisation of one training stage (Adam, cosine decay after a linear warm-up)."""

    steps: int = 2000
    """Optimiser steps of the stage."""
    batch_objects: int = 4
    """Samples (objects) per batch."""
    points: int = 8192
    """Points per sample of the stage's main point group."""
    extra_points: int = 1024
    """Points per sample of the other point groups (pose: UDF queries, posed surface)."""
    lr: float = 1e-4
    """Peak learning rate of the network weights."""
    code_lr: float = 1e-3
    """Peak learning rate of the latent codes (auto-decoder)."""
    warmup_steps: int = 50
    """Linear warm-up from 1% of the peak."""
    final_lr_factor: float = 0.05
    """The cosine decay ends at this fraction of the peak."""
    grad_clip: float = 1.0
    """Global gradient-norm clip (0 = off)."""
    time_share: float = 1.0
    """Relative share of a total time budget (``train(..., budget_s=)``) this stage may use."""


@dataclass(frozen=True, kw_only=True)
class IdentityStage(StageConfig):
    """Identity SDF: L1 distance, gradient (normal) and eikonal terms, latent prior."""

    lr: float = 5e-5
    """SIREN's usual rate (the sine layers are sensitive)."""
    sdf_weight: float = 1.0
    """L1 between predicted and true SDF, both clamped to +-sdf_clamp."""
    sdf_clamp: float = 0.1
    """DeepSDF's clamp delta (m): far values only need the right sign and a large magnitude."""
    normal_weight: float = 0.05
    """(1 - cos) between the SDF gradient and the true normals (when the data has them)."""
    eikonal_weight: float = 0.02
    """(|grad f| - 1)^2: a distance field, also where no sample constrains it."""
    latent_weight: float = 1e-4
    """||z_i||^2 prior of the codes (Gaussian)."""
    analytic_gradient: bool | None = None
    """The SDF's spatial gradient from the network's written-out chain rule
    (``IdentitySDF.value_and_gradient``: one backward per step, which torch.compile needs) or
    from autograd.grad(create_graph=True), the double backward. None (default): the analytic one
    when the step is compiled (``TrainConfig.compile``), autograd's when eager (as fast or faster
    eagerly: on the 2-core CPU the analytic clothing step measured 0.64-0.85x); true / false
    force one."""


@dataclass(frozen=True, kw_only=True)
class ClothingStage(StageConfig):
    """Clothing UDF: L1 distance, gradient matching, latent prior."""

    udf_weight: float = 1.0
    """L1 between predicted and true (clipped) UDF."""
    grad_weight: float = 0.02
    """||grad f - g||^2 where the true UDF lies in (grad_min, grad_max)."""
    grad_min: float = 1e-4
    """(m) below this the true gradient is undefined (on the surface)."""
    grad_max: float = 0.09
    """(m) above this the clipped UDF is flat (no gradient to match)."""
    latent_weight: float = 1e-4
    """||z_c||^2 prior of the codes."""
    analytic_gradient: bool | None = None
    """The UDF's spatial gradient from the network's written-out chain rule
    (``ClothingUDF.value_and_gradient``) or autograd's double backward; None: as in the identity
    stage (analytic when compiled)."""


@dataclass(frozen=True, kw_only=True)
class ShapeStage(StageConfig):
    """Shape deformation: L1 between moved mean-shape points and their shaped positions."""

    points_weight: float = 1.0
    """Per-point Euclidean error of x + dx_s(x, beta_s) against the shaped point."""


@dataclass(frozen=True, kw_only=True)
class SkinningStage(StageConfig):
    """Skinning field: KL divergence from the true weights to the predicted ones (`losses.skinning_terms`)."""

    weights_weight: float = 1.0
    """Weight of sum over joints of w log(w / W(x)), mean over points."""


@dataclass(frozen=True, kw_only=True)
class PoseStage(StageConfig):
    """Pose displacement: landmark, UDF consistency, displacement and collision terms.
    The other networks and every code are frozen in this stage."""

    landmark_weight: float = 1.0
    """Euclidean error (m) of posed canonical points against their correspondences x_p."""
    udf_consistency_weight: float = 0.5
    """|dist(posed q, posed garment) - UDF_c(q)| for canonical queries q near the garment: the
    deformation keeps distances to the garment (cloth barely stretches)."""
    displacement_weight: float = 0.01
    """|dx_p| (L1): prefer explaining the pose by skinning."""
    collision_weight: float = 1.0
    """max(0, eps - f_i(x_c + dx_p)) on garment points: cloth stays outside the body."""
    collision_eps: float = 0.002
    """eps (m) of the collision term."""
    unposed_weight: float = 1.0
    """|x_s - x_u|: the shaped, displaced canonical point against the posed drape unposed by reverse
    LBS (shard pose records; absent in sources without them)."""
    posed_udf_weight: float = 0.5
    """|dist(q_p, deformed clothed points) - UDF_p(q_p)| for posed-space queries q_p with their exact
    posed distances (shard pose records)."""
    posed_udf_max: float = 0.05
    """posed queries farther than this (m) from the posed surface are left out of posed_udf."""


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Everything a training run needs besides the data (saved as train_config.json)."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """Network sizes."""
    stages: tuple[str, ...] = STAGES
    """Stages to run, in order (identity, clothing, shape, skinning, pose)."""
    identity: IdentityStage = field(default_factory=IdentityStage)
    """Identity stage settings."""
    clothing: ClothingStage = field(default_factory=ClothingStage)
    """Clothing stage settings."""
    shape: ShapeStage = field(default_factory=ShapeStage)
    """Shape stage settings."""
    skinning: SkinningStage = field(default_factory=SkinningStage)
    """Skinning stage settings."""
    pose: PoseStage = field(default_factory=PoseStage)
    """Pose stage settings."""
    seed: int = 0
    """Seed of the network initialisation and the data samplers."""
    checkpoint_every: int = 500
    """Steps between checkpoints (and at the end of every stage)."""
    keep_checkpoints: int = 2
    """Checkpoints kept on disk (oldest deleted first)."""
    log_every: int = 10
    """Steps between loss records (curves, history)."""
    amp: bool = True
    """On CUDA: bf16 autocast and TF32 matmuls (ignored on CPU)."""
    compile: str = "auto"
    """torch.compile of each stage's loss (forward, analytic gradients, loss terms; the backward
    follows): "auto" on CUDA only, "on", "off". Stages forced to autograd's double backward
    (``analytic_gradient = false``) run eagerly."""
    resident: str = "auto"
    """Hold each stage's whole records on the device and draw the batches there
    (``model.train.resident``) instead of streaming every batch from the host: "auto" on CUDA
    when the stage's records fit ``resident_max_gib``, "on" on any device within that limit,
    "off" always streams. A source without whole records (``records_of``) always streams."""
    resident_max_gib: float = 4.0
    """Largest records of one stage held on the device (GiB, as the source counts them, e.g. a
    shard dataset's file sizes); a larger stage streams."""

    def __post_init__(self) -> None:
        bad = [s for s in self.stages if s not in STAGES]
        if bad:
            raise ValueError(f"unknown stage(s) {bad}; stages: {', '.join(STAGES)}")
        if self.compile not in ("auto", "on", "off"):
            raise ValueError(f"compile = {self.compile!r}: choose \"auto\" (CUDA only), \"on\" or \"off\"")
        if self.resident not in ("auto", "on", "off"):
            raise ValueError(f"resident = {self.resident!r}: choose \"auto\" (CUDA only), \"on\" or \"off\"")
        if not self.resident_max_gib >= 0:
            raise ValueError(f"resident_max_gib = {self.resident_max_gib}: give a size >= 0 (GiB)")

    def compiles(self, device_type: str) -> bool:
        """Whether stage losses go through torch.compile on this device type."""
        return self.compile == "on" or (self.compile == "auto" and device_type == "cuda")

    def holds_records(self, device_type: str) -> bool:
        """Whether stages try to hold their records on this device type (``resident``)."""
        return self.resident == "on" or (self.resident == "auto" and device_type == "cuda")

    def stage(self, name: str) -> StageConfig:
        return getattr(self, name)
