"""The backend seam: what the run driver needs from whatever advances the equations of motion.

The driver (``engine.run_state``, ``engine.simulate``), checkpoints and measurements talk to a
``Backend`` only. The host ``EngineState`` (numpy arrays) is the reference copy of a run: a
backend may keep its own copy elsewhere (a GPU) and must bring the host arrays up to date in
``sync`` before the driver reads them (checkpoints, trajectory frames, results). A backend is
picked by name (``EngineSettings.backend``): ``"cpu"`` is the numba engine, ``"cuda"`` the
numba-cuda kernels on a GPU (``md.cuda``), ``"auto"`` is chosen per configuration: the first
of ``model.AUTO_ORDER`` that runs here for real (never numba's CUDA simulator) and supports
the configuration (cuda where a GPU is present and it implements the point, else cpu).

Each backend answers ``supports(cfg)``: None when it can run the configuration, else the
reason, naming the parameter. A backend named explicitly for a configuration it cannot run
is refused before any work (``choose_backend``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

from shearjam.errors import ConfigError
from shearjam.md.cpu import CpuBackend
from shearjam.md.cuda.backend import CudaBackend
from shearjam.model import AUTO_ORDER, BACKEND_CHOICES, BACKEND_NAMES

if TYPE_CHECKING:
    from shearjam.config import RunConfig
    from shearjam.md.state import EngineState


@runtime_checkable
class Backend(Protocol):
    """Advances the state of one run.

    Life cycle: ``start(state)`` once per session of a run (a new state, or one restored
    from a checkpoint), then any number of ``advance(state, nsteps)``, with ``sync(state)``
    before the host arrays are read.
    """

    name: ClassVar[str]

    def start(self, state: EngineState) -> None:
        """Take over ``state``: build the neighbour lists and work arrays it needs."""
        ...

    def advance(self, state: EngineState, nsteps: int) -> None:
        """Advance by exactly ``nsteps`` steps, filling the records on the way; raise
        ``BlowUpError`` (state left at the failing step) when the run blows up."""
        ...

    def sync(self, state: EngineState) -> None:
        """Bring the host arrays of ``state`` up to date."""
        ...

    @staticmethod
    def supports(cfg: RunConfig) -> str | None:
        """None when this backend can run ``cfg``, else why not (naming the parameter)."""
        ...


#: backends by name (``model.BACKEND_NAMES``). A backend class has ``supports(cfg)``,
#: ``available()`` (it runs here for real: what "auto" and the tests' fixture use) and may
#: have ``usable()`` (it can run when named, e.g. cuda in numba's simulator) and
#: ``unavailable_reason()`` (the message when it cannot).
BACKENDS: dict[str, type] = {"cpu": CpuBackend, "cuda": CudaBackend}
assert tuple(BACKENDS) == BACKEND_NAMES, "md.backend.BACKENDS and model.BACKEND_NAMES differ"


def available_backends() -> list[str]:
    """Names of the backends that can run on this machine."""
    return [name for name, cls in BACKENDS.items() if cls.available()]


def choose_backend(name: str, cfg: RunConfig | None = None) -> str:
    """The backend that runs ``cfg`` for the setting ``name``.

    ``"auto"``: the first of ``AUTO_ORDER`` that runs here for real and supports ``cfg``
    (without ``cfg``: the first that runs here). A backend named explicitly must be usable
    here and support ``cfg``; otherwise ConfigError, before any work, naming the parameter
    it cannot run and why.
    """
    if name == "auto":
        for candidate in AUTO_ORDER:
            cls = BACKENDS[candidate]
            if cls.available() and (cfg is None or cls.supports(cfg) is None):
                return candidate
        raise ConfigError("no backend available here supports this configuration")
    if name not in BACKENDS:
        raise ConfigError(f"backend = {name!r} is not one of {', '.join(BACKEND_CHOICES)}")
    cls = BACKENDS[name]
    if not getattr(cls, "usable", cls.available)():
        why = cls.unavailable_reason() if hasattr(cls, "unavailable_reason") else \
            "it cannot run on this machine"
        raise ConfigError(f"backend {name!r} is not available: {why}; available: "
                          f"{', '.join(available_backends())}")
    why = cls.supports(cfg) if cfg is not None else None
    if why is not None:
        raise ConfigError(f"backend {name!r} cannot run this configuration: {why}")
    return name


def get_backend(name: str, cfg: RunConfig | None = None) -> Backend:
    """A backend instance for the setting ``name`` and configuration ``cfg``
    (``choose_backend``)."""
    return BACKENDS[choose_backend(name, cfg)]()


def check_backend(name: str, cfg: RunConfig | None = None) -> None:
    """Raise ConfigError now (before any work) when backend ``name`` cannot run here, or
    cannot run ``cfg`` (``choose_backend``)."""
    choose_backend(name, cfg)
