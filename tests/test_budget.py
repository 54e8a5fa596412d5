"""Error budgets of the collapse exponents (analysis.budget) on synthetic scaling data made
with known exponents: the central values recover them within their total errors, each
systematic source appears when its choice matters, and what cannot be evaluated is named."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.budget import (
    PARAMETERS,
    exponent_budget,
    phi_j_scan,
    seed_error_scale,
)
from shearjam.analysis.collapse import fit_collapse
from shearjam.analysis.theory import exponents, synthetic_table
from shearjam.errors import ConfigError

PHI_TRUE = 0.8430
OFFSETS = np.array([0.002, 0.005, 0.01, 0.02, 0.03])
RATES = np.geomspace(5e-7, 5e-5, 5)


def _theory() -> dict[str, float]:
    e = exponents(1.0)
    return {"alpha": e.x_phi / e.x_gamma, "x_phi": e.x_phi, "y_phi": e.y_phi,
            "x_gamma": e.x_gamma, "y_gamma": e.y_gamma}


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    phis = np.concatenate([PHI_TRUE - OFFSETS[::-1], PHI_TRUE + OFFSETS])
    small = synthetic_table(dim=2, phis=phis, rates=RATES, phi_j=PHI_TRUE, noise=0.03, n=1000,
                            seed=3)
    near = phis[np.abs(phis - PHI_TRUE) < 0.006]
    big = synthetic_table(dim=2, phis=near, rates=RATES, phi_j=PHI_TRUE, noise=0.03, n=4000,
                          seed=4)
    return pd.concat([small, big], ignore_index=True)


def test_budget_recovers_the_exponents_within_the_total_error(table):
    budget = exponent_budget(table, 2, (PHI_TRUE, 0.0, "exact"), _theory(), n_bootstrap=30)
    assert set(budget.systematics) == {"rate window", "Phi window", "system size", "correction"}
    assert "phi_J" not in budget.systematics  # phi_J exact: nothing to vary
    assert budget.missing == {"phi_J": "its error is not known"}
    for name in PARAMETERS:
        assert abs(budget.values[name] - _theory()[name]) <= 3 * budget.total(name), name
        assert budget.stat[name] > 0
        assert abs(budget.distance(name)) <= 3


def test_an_uncertain_phi_j_adds_its_systematic_and_grows_the_total(table):
    exact = exponent_budget(table, 2, (PHI_TRUE, 0.0, "exact"), _theory(), n_bootstrap=20)
    loose = exponent_budget(table, 2, (PHI_TRUE, 0.002, "loose"), _theory(), n_bootstrap=20)
    assert "phi_J" in loose.systematics
    for name in ("alpha", "x_phi", "y_phi"):
        assert loose.systematics["phi_J"][name] > 0
        assert loose.total(name) > exact.total(name)
    text = loose.markdown()
    assert "φ_J = 0.84300 ± 0.00200 (loose)" in text
    assert "lower bounds" not in text


def test_stat_is_the_larger_bootstrap_and_error_scale_multiplies_the_parametric_one(table):
    """The statistical error is never below the parametric bootstrap's; with the errors
    scaled by 6 (packings scattering far beyond their blocking errors) it is that bootstrap,
    6 times as large."""
    rows = table[table["n"] == 1000]
    parametric = fit_collapse(rows, ["T", "S"], 2, fix={"phi_J": PHI_TRUE},
                              n_bootstrap=20).errors
    one = exponent_budget(table, 2, (PHI_TRUE, 0.0, "x"), _theory(), n_bootstrap=20)
    six = exponent_budget(table, 2, (PHI_TRUE, 0.0, "x"), _theory(), error_scale=6.0,
                          n_bootstrap=20)
    for name in ("alpha", "y_phi"):
        assert one.stat[name] >= parametric[name] * (1 - 1e-9)
        assert six.stat[name] == pytest.approx(6 * parametric[name], rel=0.4)
    with pytest.raises(ConfigError, match="error_scale"):
        exponent_budget(table, 2, (PHI_TRUE, 0.0, "x"), _theory(), error_scale=0.5)


def test_sources_that_cannot_be_evaluated_are_named(table):
    one_size = table[table["n"] == 1000]
    budget = exponent_budget(one_size, 2, (PHI_TRUE, 0.0, "x"), _theory(), phi_cut=1.0,
                             n_bootstrap=10)
    assert budget.missing["system size"] == "one system size"
    assert "Phi window" in budget.missing
    assert "lower bounds" in budget.markdown()


def test_seed_error_scale_measures_the_scatter_beyond_the_errors():
    """Packings drawn with twice the scatter their errors state: chi2/dof about 4, a
    scale about 2; packings within their errors: 1."""
    rng = np.random.default_rng(0)
    rows = []
    for phi in (0.84, 0.85):
        for seed in range(6):
            for q_true in (1.0,):
                rows.append({"dim": 2, "n": 1000, "phi": phi, "rate": 1e-5, "seed": seed,
                             "T": q_true + 0.02 * rng.standard_normal(), "T_err": 0.01,
                             "S": q_true + 0.01 * rng.standard_normal(), "S_err": 0.01})
    df = pd.DataFrame(rows)
    both = seed_error_scale(df)
    assert 1.3 < both < 2.3
    assert seed_error_scale(df, ("S",)) < 1.5
    assert seed_error_scale(df.drop_duplicates(["phi"])) == 1.0


def test_phi_j_scan_moves_the_exponents(table):
    scan = phi_j_scan(table[table["n"] == 1000], 2, [PHI_TRUE - 0.001, PHI_TRUE + 0.001],
                      n_bootstrap=5)
    assert len(scan) == 2 and scan["y_phi"].notna().all()
    # a phi_J above the true one puts the jammed branch's yield stress closer to phi_J:
    # its |Phi| exponent comes out smaller
    assert scan["y_phi"].iloc[1] < scan["y_phi"].iloc[0]
