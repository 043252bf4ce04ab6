"""Bodies for the add-on's commands: parameters as data (body.json) and the body they build."""
from __future__ import annotations

import numpy as np


def body_params(shape: dict[str, float], identity: dict[str, float]) -> dict:
    """body.json's parameters: {"shape": {phenotype: value}, "identity": {label: value}}, validated by
    the body model's own checks (ValueError names the parameter)."""
    from model.body import spaces

    beta_s = np.array([[shape.get(k, spaces.MEAN_SHAPE_VALUE) for k in spaces.SHAPE_LABELS]])
    beta_i = np.array([[identity.get(k, 0.0) for k in spaces.IDENTITY_LABELS]])
    spaces.validate_beta_s(beta_s)
    spaces.validate_beta_i(beta_i)
    return {"shape": {k: float(v) for k, v in zip(spaces.SHAPE_LABELS, beta_s[0])},
            "identity": {k: float(v) for k, v in zip(spaces.IDENTITY_LABELS, beta_i[0]) if v != 0.0}}


def built_body(params: dict):
    """The BuiltBody (pipeline.bodies.build) of body.json's parameters, on the project's body model."""
    from model.body import spaces
    from pipeline.bodies.artifact import body_model
    from pipeline.bodies.build import build_body

    try:
        beta_s = np.array([float(params["shape"][k]) for k in spaces.SHAPE_LABELS])
        beta_i = np.array([float(params.get("identity", {}).get(k, 0.0)) for k in spaces.IDENTITY_LABELS])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"body.json: 'shape' needs every phenotype {list(spaces.SHAPE_LABELS)}: {exc}") from None
    return build_body(body_model(), beta_s, beta_i)
