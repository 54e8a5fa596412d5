"""shearjam: sheared frictionless granular matter near jamming, and its scaling analysis."""

from . import _numba_cache
from ._version import __version__
from .config import RunConfig
from .errors import BlowUpError, ConfigError, ShearjamError

_numba_cache.configure()

__all__ = ["__version__", "RunConfig", "ConfigError", "BlowUpError", "ShearjamError"]
