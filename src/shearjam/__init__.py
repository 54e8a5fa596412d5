"""shearjam: sheared frictionless granular matter near jamming, and its scaling analysis.

The public API, by layer (``docs/model.md`` fixes the physics and conventions):

- configuration: ``RunConfig`` (the physics of a state point), ``EngineSettings`` (speed only);
- the engine: ``simulate(config, settings, initial=...) -> RunResult`` (``initial``: an
  ``InitialState``, a GSD or .npz file, or arrays; by default a random packing);
- campaigns: ``load_campaign``, ``run_campaign``, ``Store``;
- analysis: ``exponents(delta)``, ``fit_collapse``, ``collapse_quality``, ``analyze_table``,
  ``plot_all``.

Everything is imported on first use, so that ``import shearjam`` (and ``shearjam --version``)
stays quick.
"""

from __future__ import annotations

import importlib
from typing import Any

from shearjam import _numba_cache
from shearjam._version import __version__
from shearjam.errors import BlowUpError, ConfigError, ShearjamError, StoreError

_numba_cache.configure()

#: public names imported on first use: name -> module. The configuration too: it needs numpy,
#: and until ``shearjam.cli`` has set its signal handlers a Ctrl-C gives Python's traceback
_LAZY = {
    "RunConfig": "shearjam.config",
    "EngineSettings": "shearjam.config",
    "simulate": "shearjam.md.engine",
    "RunResult": "shearjam.md.result",
    "InitialState": "shearjam.md.start_state",
    "Campaign": "shearjam.campaign.spec",
    "load_campaign": "shearjam.campaign.spec",
    "point_id": "shearjam.campaign.spec",
    "run_campaign": "shearjam.campaign.sweep",
    "Store": "shearjam.campaign.store",
    "exponents": "shearjam.analysis.theory",
    "fit_collapse": "shearjam.analysis.collapse",
    "collapse_quality": "shearjam.analysis.collapse",
    "analyze_table": "shearjam.analysis.fits",
    "load_table": "shearjam.analysis.fits",
    "plot_all": "shearjam.analysis.plots",
}

__all__ = ["__version__", "ConfigError", "BlowUpError", "ShearjamError", "StoreError",
           *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'shearjam' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
