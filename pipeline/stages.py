"""The product's stage kinds: importing this module registers them all."""
from pipeline.bodies import stage as _bodies  # noqa: F401
from pipeline.patterns import stage as _patterns  # noqa: F401
from pipeline.sim import stages as _sim  # noqa: F401
