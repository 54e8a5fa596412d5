"""``CudaBackend``: one run on the GPU through the ``md.backend`` protocol (a batch of one)."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from shearjam.md import cuda as cuda_pkg
from shearjam.md import integrator as itg

if TYPE_CHECKING:
    from shearjam.config import RunConfig
    from shearjam.md.cuda.batch import Batch
    from shearjam.md.state import EngineState


class CudaBackend:
    """The numba-cuda kernels on one GPU (``batch.Batch`` with a single system).

    The device holds the run between ``start`` and ``sync``; ``sync`` copies it back into
    the host state in the CPU layout, so a checkpoint written from either backend resumes
    on either. ``available``: a real GPU (what ``--backend auto`` and the test fixture
    look at); ``usable``: a GPU or numba's CUDA simulator (NUMBA_ENABLE_CUDASIM=1), what
    naming ``cuda`` explicitly needs; ``supports``: whether the kernels implement a
    configuration (answered without importing numba.cuda, so on any machine).
    """

    name: ClassVar[str] = "cuda"
    #: the contact laws the kernels implement (``md.cuda.laws.CUDA_LAWS``, which a test
    #: checks against this list; this one is read without importing numba.cuda)
    LAWS: ClassVar[tuple[str, ...]] = ("power_law", "frictional", "hertz_mindlin")

    def __init__(self) -> None:
        self.batch: Batch | None = None

    def start(self, state: EngineState) -> None:
        from shearjam.md.cuda.batch import Batch

        self.batch = Batch([state])

    def advance(self, state: EngineState, nsteps: int) -> None:
        from shearjam.md.blowup import blowup_error

        status = int(self._batch(state).advance([nsteps])[0])
        if status != itg.STATUS_OK:
            self.batch.sync()
            raise blowup_error(state.config, status, state.step)

    def sync(self, state: EngineState) -> None:
        self._batch(state).sync()

    def _batch(self, state: EngineState) -> Batch:
        """The batch holding ``state``; started from the host arrays where it holds another
        one (a deep copy of a state gets a new backend, ``__deepcopy__``)."""
        if self.batch is None or self.batch.states[0] is not state:
            self.start(state)
        return self.batch

    def __deepcopy__(self, memo: dict) -> CudaBackend:
        """A fresh backend: the copy of a state starts on the device from its host arrays
        (those of the last ``sync``)."""
        return CudaBackend()

    @staticmethod
    def supports(cfg: RunConfig) -> str | None:
        """None where the kernels implement ``cfg``, else why not, naming the parameter."""
        law = getattr(cfg, "contact_law", "power_law")
        if law not in CudaBackend.LAWS:
            return (f"contact_law = {law!r} is not implemented by the cuda backend (it has: "
                    f"{', '.join(CudaBackend.LAWS)}); use --backend cpu or auto")
        if cfg.exclude_rattlers:
            return ("exclude_rattlers = true is not implemented by the cuda backend (the "
                    "rattler-free Z is computed on the CPU only); use --backend cpu or auto, "
                    "or exclude_rattlers = false")
        return None

    @staticmethod
    def available() -> bool:
        return cuda_pkg.gpu_present()

    @staticmethod
    def usable() -> bool:
        return cuda_pkg.gpu_present() or cuda_pkg.simulator_requested()

    @staticmethod
    def unavailable_reason() -> str:
        return cuda_pkg.unavailable_reason()
