"""Networks of the four-space model (torch only; CPU and CUDA alike).

Modules: ``encoding`` (unit box + positional encoding), ``layers`` (activations, inits),
``siren`` (identity SDF, FiLM SIREN), ``clothing`` (clothing UDF, FiLM residual MLP), ``mlp``
(skip MLP), ``fields`` (shape, pose and skinning fields), ``kinematics`` (Rodrigues, forward
kinematics, LBS), ``model`` (``FourSpaceModel`` + latent tables), configs <-> JSON in ``core.config``.
Saving and loading models: ``model.train.checkpoint`` (safetensors + JSON).
"""
from model.nets.clothing import ClothingConfig, ClothingUDF
from model.nets.encoding import EncodingConfig, PositionalEncoding
from model.nets.fields import PoseConfig, PoseField, ShapeConfig, ShapeField, SkinningConfig, SkinningField
from model.nets.mlp import ConditionedMLP, MLPConfig
from model.nets.model import FourSpaceModel, LatentTable, ModelConfig
from model.nets.siren import IdentityConfig, IdentitySDF

__all__ = ["ClothingConfig", "ClothingUDF", "ConditionedMLP", "EncodingConfig", "FourSpaceModel",
           "IdentityConfig", "IdentitySDF", "LatentTable", "MLPConfig", "ModelConfig",
           "PoseConfig", "PoseField", "PositionalEncoding", "ShapeConfig", "ShapeField",
           "SkinningConfig", "SkinningField"]
