"""The backend seam: what the run driver needs from whatever advances the equations of motion.

The driver (``engine.run_state``, ``engine.simulate``), checkpoints and measurements talk to a
``Backend`` only. The host ``EngineState`` (numpy arrays) is the reference copy of a run: a
backend may keep its own copy elsewhere (a GPU) and must bring the host arrays up to date in
``sync`` before the driver reads them (checkpoints, trajectory frames, results). A backend is
picked by name (``EngineSettings.backend``): ``"cpu"`` is the numba engine, ``"cuda"`` the
numba-cuda kernels on a GPU (``md.cuda``), ``"auto"`` the best one available here (cuda where
a GPU is present, never numba's CUDA simulator).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

from shearjam.errors import ConfigError
from shearjam.md.cuda.backend import CudaBackend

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


class CpuBackend:
    """The numba kernels on this machine's cores (``EngineSettings.threads`` of them per run).

    The host arrays are the kernels' own, so ``sync`` has nothing to do.
    """

    name: ClassVar[str] = "cpu"

    def start(self, state: EngineState) -> None:
        from shearjam.md.engine import _ensure_scratch

        _ensure_scratch(state, state.settings.threads)

    def advance(self, state: EngineState, nsteps: int) -> None:
        from shearjam.md.engine import _step_chunk

        _step_chunk(state, nsteps)

    def sync(self, state: EngineState) -> None:
        return None

    @staticmethod
    def available() -> bool:
        return True


#: backends by name; ``"auto"`` picks the first available in ``AUTO_ORDER``. A backend class
#: has ``available()`` (it runs here for real: what "auto" and the tests' fixture use) and may
#: have ``usable()`` (it can run when named, e.g. cuda in numba's simulator) and
#: ``unavailable_reason()`` (the message when it cannot).
BACKENDS: dict[str, type] = {"cpu": CpuBackend, "cuda": CudaBackend}
AUTO_ORDER = ("cuda", "cpu")
#: what ``EngineSettings.backend`` accepts
BACKEND_CHOICES = ("auto", *BACKENDS)


def available_backends() -> list[str]:
    """Names of the backends that can run on this machine."""
    return [name for name, cls in BACKENDS.items() if cls.available()]


def get_backend(name: str) -> Backend:
    """A backend instance for ``name`` (``"auto"``: the first available of ``AUTO_ORDER``)."""
    if name == "auto":
        name = next(n for n in AUTO_ORDER if BACKENDS[n].available())
    if name not in BACKENDS:
        raise ConfigError(f"backend = {name!r} is not one of {', '.join(BACKEND_CHOICES)}")
    cls = BACKENDS[name]
    if not getattr(cls, "usable", cls.available)():
        why = cls.unavailable_reason() if hasattr(cls, "unavailable_reason") else \
            "it cannot run on this machine"
        raise ConfigError(f"backend {name!r} is not available: {why}; available: "
                          f"{', '.join(available_backends())}")
    return cls()


def check_backend(name: str, cfg: RunConfig | None = None) -> None:
    """Raise ConfigError now (before any work) when backend ``name`` cannot run here, or
    cannot run ``cfg`` (a backend's ``check_config``)."""
    backend = get_backend(name)
    if cfg is not None and hasattr(backend, "check_config"):
        backend.check_config(cfg)
