"""The product's stage kinds: importing this module registers them all."""
from pipeline.bodies import stage as _bodies  # noqa: F401
from pipeline.patterns import stage as _patterns  # noqa: F401
from pipeline.sim import stages as _sim  # noqa: F401
from pipeline.canon import stage as _canon  # noqa: F401
from pipeline.fields import stage as _fields  # noqa: F401
from pipeline.shards import stage as _shards  # noqa: F401
from pipeline.training import stage as _training  # noqa: F401
