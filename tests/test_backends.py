"""The engine through the backend seam: the same tests on every backend available here.

The ``backend`` fixture (conftest.py) runs each test once per name in
``md.backend.available_backends()``; a new backend inherits the suite by registering itself.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError
from shearjam.md import checkpoint
from shearjam.md import integrator as itg
from shearjam.md.backend import BACKEND_CHOICES, Backend, CpuBackend, get_backend
from shearjam.md.engine import initial_state, run_state, simulate

CFG = RunConfig(dim=2, n=128, phi=0.84, rate=1e-3, equil_strain=0.1, strain=0.4,
                sample_every=10)


def test_the_driver_uses_the_backend_named_in_the_settings(backend: str) -> None:
    state = initial_state(CFG, EngineSettings(backend=backend))
    assert isinstance(state.backend, Backend) and state.backend.name == backend
    run_state(state, stop_after_steps=50)
    assert state.step == 50


def test_a_sheared_run_balances_its_energy(backend: str) -> None:
    """<gammadot S V> = <Dis> in steady shear, whatever computes it."""
    cfg = RunConfig(dim=2, n=256, phi=0.82, rate=1e-3, equil_strain=1.0, strain=10.0)
    result = simulate(cfg, EngineSettings(backend=backend))
    assert result.summary["engine"]["backend"] == backend
    assert abs(result.summary["energy_balance"]) < 0.02
    assert result.T > 0 and result.S > 0 and 2.0 < result.Z < 6.0


def test_cutting_a_run_into_calls_and_checkpoints_changes_nothing(backend, tmp_path) -> None:
    """Advanced in one call, or in pieces with a checkpoint written and read between them,
    a run ends bit for bit the same."""
    settings = EngineSettings(backend=backend)
    whole = initial_state(CFG, settings)
    cut = copy.deepcopy(whole)
    run_state(whole, stop_after_steps=700)
    run_state(cut, stop_after_steps=233)
    checkpoint.write(cut, tmp_path)
    resumed = checkpoint.load(tmp_path, CFG, settings)
    for steps in (1, 66, 400):
        run_state(resumed, stop_after_steps=steps)
    assert resumed.step == whole.step == 700
    for name in ("x", "u", "f", "acc", "records"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(whole, name),
                                      err_msg=name)
    assert resumed.istate[itg.I_RECORD] == whole.istate[itg.I_RECORD]


def test_auto_picks_an_available_backend() -> None:
    assert get_backend("auto").name in BACKEND_CHOICES
    assert isinstance(get_backend("cpu"), CpuBackend)


@pytest.mark.parametrize("name", ["gpu", "", "CPU"])
def test_an_unknown_backend_is_refused_naming_the_choices(name: str) -> None:
    with pytest.raises(ConfigError, match="backend must be one of auto, cpu"):
        EngineSettings(backend=name)
