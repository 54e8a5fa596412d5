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


# -- capabilities per configuration (issue 35) -----------------------------------------------
#: a frictional point: both backends run it
FRICTIONAL = RunConfig(dim=2, n=128, phi=0.84, rate=1e-3, equil_strain=0.1, strain=0.4,
                       sample_every=10, contact_law="frictional", mu=0.5)
#: a point the CPU runs and the cuda backend does not (the rattler-free Z)
CPU_ONLY = FRICTIONAL.replace(contact_law="power_law", exclude_rattlers=True)


@pytest.fixture
def gpu_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """This machine as one with a real GPU (``md.cuda.gpu_present``); nothing is run on it."""
    import shearjam.md.cuda as cuda_pkg

    monkeypatch.setattr(cuda_pkg, "gpu_present", lambda: True)


def test_every_backend_answers_whether_it_supports_a_configuration() -> None:
    from shearjam.md.backend import BACKENDS

    for name, cls in BACKENDS.items():
        assert cls.supports(CFG) is None, name
    assert CpuBackend.supports(FRICTIONAL) is None
    assert BACKENDS["cuda"].supports(FRICTIONAL) is None
    assert CpuBackend.supports(CPU_ONLY) is None
    reason = BACKENDS["cuda"].supports(CPU_ONLY)
    assert isinstance(reason, str) and "exclude_rattlers" in reason


def test_auto_chooses_per_configuration(gpu_here) -> None:
    """On a GPU machine "auto" gives cuda what it supports and the CPU the rest: a run
    that cuda cannot do, with backend "auto", runs (on the CPU) instead of failing."""
    from shearjam.md.backend import choose_backend

    assert choose_backend("auto", CFG) == choose_backend("auto", FRICTIONAL) == "cuda"
    assert choose_backend("auto", CPU_ONLY) == "cpu"
    state = initial_state(CPU_ONLY, EngineSettings(backend="auto"))
    assert state.backend.name == "cpu"


def test_auto_never_picks_cuda_without_a_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    import shearjam.md.cuda as cuda_pkg
    from shearjam.md.backend import choose_backend

    monkeypatch.setattr(cuda_pkg, "gpu_present", lambda: False)
    assert choose_backend("auto", CFG) == choose_backend("auto") == "cpu"


def test_naming_cuda_for_what_it_cannot_run_is_refused_before_any_work(gpu_here, capsys,
                                                                       tmp_path) -> None:
    from shearjam.cli import main

    with pytest.raises(ConfigError, match="backend 'cuda' cannot run .*exclude_rattlers"):
        initial_state(CPU_ONLY, EngineSettings(backend="cuda"))
    out = tmp_path / "run"
    rc = main(["run", "--n", "128", "--phi", "0.84", "--rate", "1e-3", "--exclude-rattlers",
               "--backend", "cuda", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "exclude_rattlers" in err and "cuda" in err, err
    assert not out.exists()


def _mixed_campaign():
    from shearjam.campaign.spec import Campaign

    return Campaign(name="mixed", configs=(CFG, CPU_ONLY, CFG.replace(seed=1)))


def test_a_campaign_chooses_the_backend_per_point(gpu_here, monkeypatch, tmp_path) -> None:
    """With "auto" on a GPU machine the points cuda supports go to the GPU batches and the
    others to the CPU workers: a campaign mixing points cuda can and cannot run runs."""
    from shearjam.campaign import sweep

    where: dict[str, list[RunConfig]] = {"gpu": [], "cpu": []}
    monkeypatch.setattr(sweep, "_run_gpu", lambda todo, *a, **k: where["gpu"].extend(
        t.config for t in todo))
    monkeypatch.setattr(sweep, "_run_local", lambda todo, *a, **k: where["cpu"].extend(
        t.config for t in todo))
    sweep.run_campaign(_mixed_campaign(), tmp_path / "store", backend="auto", progress=False)
    assert sorted(c.seed for c in where["gpu"]) == [0, 1]
    assert not any(c.exclude_rattlers for c in where["gpu"])
    assert where["cpu"] == [CPU_ONLY]


def test_a_campaign_naming_cuda_refuses_the_points_it_cannot_run(gpu_here, tmp_path) -> None:
    from shearjam.campaign import sweep

    with pytest.raises(ConfigError, match="exclude_rattlers"):
        sweep.run_campaign(_mixed_campaign(), tmp_path / "store", backend="cuda",
                           progress=False)
    assert not (tmp_path / "store").exists()
