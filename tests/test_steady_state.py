"""Steady shear: exact energy budget and the known rheological regimes (docs/model.md)."""

from __future__ import annotations

import numpy as np
import pytest

from shearjam.config import RunConfig
from shearjam.md.engine import simulate


def run(**kw):
    return simulate(RunConfig(n=256, equil_strain=1.0, **kw)).summary


def mean_of_seeds(point: dict, seeds: int, keys: tuple[str, ...]) -> dict:
    """Means over independent seeds; the error of each is the larger of the combined blocking
    error and the seed-to-seed scatter."""
    runs = [run(**point, seed=s) for s in range(seeds)]
    out = {}
    for key in keys:
        values = np.array([r[key] for r in runs])
        blocking = np.sqrt(sum(r[key + "_err"] ** 2 for r in runs)) / len(runs)
        scatter = values.std(ddof=1) / np.sqrt(len(runs))
        out[key], out[key + "_err"] = values.mean(), max(blocking, scatter)
    return out


@pytest.mark.parametrize("dim, phi, strain", [(2, 0.82, 10.0), (3, 0.62, 10.0), (4, 0.44, 5.0)])
def test_energy_balance(dim, phi, strain):
    # in steady state the work of the shear, gammadot S V, is all dissipated by the dashpots
    s = run(dim=dim, phi=phi, rate=1e-3, strain=strain)
    assert s["T"] > 0 and s["S"] > 0 and s["P"] > 0
    assert abs(s["energy_balance"]) < 0.02
    assert s["omega"] == pytest.approx(1e-3 * s["S"] / (s["number_density"] * s["T"]))


@pytest.mark.parametrize("dim, phi", [(2, 0.84), (3, 0.64)])
def test_energy_balance_with_tangential_damping(dim, phi):
    """A dashpot on the full relative velocity makes the pressure tensor asymmetric: the
    power of the shear is -gammadot V P_yx (here 20-25 % above gammadot S V, S = -P_xy), and
    that is what the dashpots dissipate."""
    s = run(dim=dim, phi=phi, rate=1e-3, strain=4.0, tangential_damping=True)
    assert abs(s["energy_balance"]) < 0.02
    volume = s["box"] ** dim
    assert 1e-3 * s["S"] * volume < 0.9 * s["dissipation"]  # S alone would miss the budget


def test_bagnold_regime():
    # below jamming (2D, phi = 0.78): S and T scale as gammadot^2. Four seeds per rate: a
    # strain-5 run's blocking error underestimates its seed-to-seed scatter here
    slow = mean_of_seeds(dict(dim=2, phi=0.78, rate=1e-4, strain=5.0), 4, ("S", "T"))
    fast = mean_of_seeds(dict(dim=2, phi=0.78, rate=3e-4, strain=5.0), 4, ("S", "T"))
    for key in ("S", "T"):
        a, ea = slow[key] / 1e-4**2, slow[key + "_err"] / 1e-4**2
        b, eb = fast[key] / 3e-4**2, fast[key + "_err"] / 3e-4**2
        assert abs(a - b) < 2.5 * (ea**2 + eb**2) ** 0.5, key
        assert (ea**2 + eb**2) ** 0.5 < 0.1 * b  # sharp enough to tell gammadot^2 from ^1.8


def test_jammed_regime():
    # above jamming (2D, phi = 0.86): a dynamic yield stress, and T proportional to gammadot
    slow = run(dim=2, phi=0.86, rate=1e-4, strain=3.0, exclude_rattlers=True)
    fast = run(dim=2, phi=0.86, rate=3e-4, strain=3.0)
    ratio = fast["S"] / slow["S"]
    assert 1.0 <= ratio < 1.5  # Bagnold would give 9, Newtonian 3
    assert fast["T"] / 3e-4 == pytest.approx(slow["T"] / 1e-4, rel=0.25)
    assert slow["Z"] > 4.0  # isostatic (2D: Z_c = 4) or above
    # without rattlers the contact network is above isostaticity, and denser than with them
    assert slow["Z_nr"] > max(4.0, slow["Z"])


def test_halving_dt_changes_nothing_near_jamming():
    # 2D, phi = 0.84 (just below phi_J = 0.84285): four independent seeds per time step
    point = dict(dim=2, phi=0.84, rate=1e-3, strain=10.0)
    coarse = mean_of_seeds(point | {"dt": 0.05}, 4, ("T", "S"))
    fine = mean_of_seeds(point | {"dt": 0.025}, 4, ("T", "S"))
    for key in ("T", "S"):
        combined = (coarse[key + "_err"] ** 2 + fine[key + "_err"] ** 2) ** 0.5
        assert abs(coarse[key] - fine[key]) < 3.0 * combined, key
        assert combined < 0.03 * fine[key]  # and the check is sharp: errors below 3 %
