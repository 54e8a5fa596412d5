"""shearjam: sheared frictionless granular matter near jamming, and its scaling analysis."""

from ._version import __version__
from .config import RunConfig
from .errors import BlowUpError, ConfigError, ShearjamError

__all__ = ["__version__", "RunConfig", "ConfigError", "BlowUpError", "ShearjamError"]
