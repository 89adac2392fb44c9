"""warpdamp: particle dampers in honeycomb sandwich beams, DEM on NVIDIA Warp coupled to modal beam dynamics."""

from ._version import __version__
from .errors import ConfigError, WarpdampError
from .modal import EulerBernoulliCantilever, ModalModel, TabulatedModalModel

__all__ = [
    "__version__",
    "ConfigError",
    "WarpdampError",
    "ModalModel",
    "EulerBernoulliCantilever",
    "TabulatedModalModel",
    "load_config",
    "run",
    "resume",
]


def __getattr__(name):
    # the config and solver pull in Warp; import them only when asked for
    if name == "load_config":
        from .config import load_config

        return load_config
    if name == "run":
        from .api import run

        return run
    if name == "resume":
        from .api import resume

        return resume
    raise AttributeError(f"module 'warpdamp' has no attribute {name!r}")
