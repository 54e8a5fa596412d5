"""Shared fixtures: hand-made states for analytic checks, and the dimensions under test.

The cuda backend's tests (test_cuda.py) run in numba's CUDA simulator unless
NUMBA_ENABLE_CUDASIM is set otherwise (0 on a GPU machine: the real device). The simulator is
never an available backend, so the ``backend`` fixture and "auto" stay on real hardware.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_ENABLE_CUDASIM", "1")

import numpy as np  # noqa: E402
import pytest

from shearjam.config import RunConfig
from shearjam.md.backend import available_backends
from shearjam.md.contact.power_law import PowerLawParams
from shearjam.md.cpu import step_chunk
from shearjam.md.engine import EngineState, Schedule, initial_state
from shearjam.md.forces import N_PAIR_MEASURES, PairOutput, Pairs
from shearjam.md.initial import Packing
from shearjam.md.kernels import compiled

DIMS = (2, 3, 4)


@pytest.fixture(params=DIMS, ids=lambda d: f"D{d}")
def dim(request) -> int:
    return request.param


def two_body_state(dim: int, speed: float, *, dt: float = 1e-3, delta: float = 1.0,
                   eta: float = 1.0, clamp: bool = False, gap: float = 0.01,
                   steps: int = 100_000) -> EngineState:
    """Two unit spheres approaching head-on along x with relative speed ``speed``, no shear."""
    cfg = RunConfig(dim=dim, n=2, phi=0.005, rate=0.0, diameters=(1.0,), fractions=(1.0,),
                    dt=dt, delta=delta, eta=eta, clamp=clamp, sample_every=1)
    box = cfg.box_length
    pos = np.full((2, dim), 0.5 * box)
    pos[0, 0] -= 0.5 + gap / 2
    pos[1, 0] += 0.5 + gap / 2
    vel = np.zeros((2, dim))
    vel[0, 0], vel[1, 0] = speed / 2, -speed / 2
    packing = Packing(pos, np.ones(2), box, 0, 0.0)
    return initial_state(cfg, packing=packing, velocities=vel,
                         schedule=Schedule(1, 1, 0, steps))


def collide(state: EngineState, max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step one by one; returns times, separations r and relative x velocities."""
    times, seps, rel = [], [], []
    for _ in range(max_steps):
        step_chunk(state, 1)
        times.append(state.step * state.config.dt)
        seps.append(abs(state.x[1, 0] - state.x[0, 0]))
        rel.append(state.u[1, 0] - state.u[0, 0])
    return np.array(times), np.array(seps), np.array(rel)


@pytest.fixture(params=available_backends())
def backend(request) -> str:
    """Each backend available on this machine in turn (``md.backend``): a test taking this
    fixture runs on all of them."""
    return request.param


def power_law_forces(x: np.ndarray, u: np.ndarray, diam: np.ndarray, pairs: tuple, shifts:
                     np.ndarray, rate: float, par: PowerLawParams, tangential: bool = False,
                     ) -> tuple[np.ndarray, PairOutput]:
    """Forces [N, D] and measurements (virial, measures, contacts) of the compiled force
    loop for the listed pairs (i, j, image), with measurements on."""
    n, d = x.shape
    f = np.empty((n, d))
    out = PairOutput(np.empty((d, d)), np.empty(N_PAIR_MEASURES), np.empty(n, np.int64))
    compiled(d, tangential).pair_forces(x, u, diam, Pairs(*pairs), shifts, rate, par, f, True,
                                        out)
    return f, out
