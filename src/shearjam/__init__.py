"""shearjam: sheared frictionless granular matter near jamming, and its scaling analysis."""

from shearjam import _numba_cache
from shearjam._version import __version__
from shearjam.config import RunConfig
from shearjam.errors import BlowUpError, ConfigError, ShearjamError

_numba_cache.configure()

__all__ = ["__version__", "RunConfig", "ConfigError", "BlowUpError", "ShearjamError"]
