"""``CudaBackend``: one run on the GPU through the ``md.backend`` protocol (a batch of one)."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from shearjam.md import integrator as itg
from shearjam.md.cuda import gpu_present, simulator_requested, unavailable_reason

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
    naming ``cuda`` explicitly needs.
    """

    name: ClassVar[str] = "cuda"

    def __init__(self) -> None:
        self.batch: Batch | None = None

    def start(self, state: EngineState) -> None:
        from shearjam.md.cuda.batch import Batch

        self.batch = Batch([state])

    def advance(self, state: EngineState, nsteps: int) -> None:
        from shearjam.md.engine import blowup_error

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
    def check_config(cfg: RunConfig) -> None:
        """Refuse a configuration this backend does not implement (``batch.check_supported``)."""
        from shearjam.md.cuda.batch import check_supported

        check_supported(cfg)

    @staticmethod
    def available() -> bool:
        return gpu_present()

    @staticmethod
    def usable() -> bool:
        return gpu_present() or simulator_requested()

    @staticmethod
    def unavailable_reason() -> str:
        return unavailable_reason()
