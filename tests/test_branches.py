"""Limiting branches and the paper's six relations (analysis.branches), on synthetic scaling
data made with known exponents: the branch fits recover the theory's limits, the relations
hold on data that obey them and fail on data that break one, and fits without enough plateau
points say so."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shearjam.analysis.branches import BRANCHES, branch_theory, fit_branches, relations_table
from shearjam.analysis.theory import exponents, synthetic_table

PHI_J = 0.8430
OFFSETS = np.array([0.005, 0.01, 0.02, 0.03, 0.04])
# the middle phi is 1e-7 above phi_J: the critical branch (the scaling form is 0/0 at Phi = 0)
PHIS = np.concatenate([PHI_J - OFFSETS[::-1], [PHI_J + 1e-7], PHI_J + OFFSETS])
RATES = np.geomspace(1e-9, 1e-4, 6)  # the lowest rates deep in the limits


def _table(exps, seed=2):
    return synthetic_table(dim=2, phis=PHIS, rates=RATES, phi_j=PHI_J, exps=exps,
                           noise=0.02, seed=seed)


def test_branches_recover_the_theory_and_the_relations_hold():
    exps = exponents(1.0)
    fits = fit_branches(_table(exps), PHI_J, exps)
    theory = branch_theory(exps)
    assert set(fits) == set(BRANCHES)
    for name, fit in fits.items():
        assert fit.determined, (name, fit.reason)
        assert abs(fit.exponent - theory[name]) <= max(3 * fit.error, 0.02), name
        assert fit.error < 0.1, name
    for relation in relations_table(fits, 1.0):
        assert relation.holds, (relation.name, relation.difference, relation.error)


def test_a_broken_mean_free_path_relation_is_found():
    """omega's Bagnold branch with z_gamma = 0.25 instead of 1/5: |Phi|^-1.5 instead of -2;
    the mean-free-path relation (13) must fail, the yield stress relation still hold."""
    exps = dataclasses.replace(exponents(1.0), z_gamma=0.25)
    fits = fit_branches(_table(exps), PHI_J, exponents(1.0))
    relations = {r.name.split()[0]: r for r in relations_table(fits, 1.0)}
    assert relations["bag"].holds is False
    assert relations["bag"].difference == pytest.approx(0.5, abs=0.1)
    assert relations["y_p"].holds


def test_branches_without_their_plateau_are_not_determined():
    exps = exponents(1.0)
    table = _table(exps)
    # near phi_J at the fastest rates: no branch reaches its limit
    fast = table[(table["rate"] >= 1e-5) & ((table["phi"] - PHI_J).abs() <= 0.011)]
    fits = fit_branches(fast, PHI_J, exps)
    assert not fits["S_bagnold"].determined
    assert "plateau" in fits["S_bagnold"].reason
    assert math.isnan(fits["S_bagnold"].exponent)
    relation = relations_table(fits, 1.0)[1]
    assert relation.holds is None and "S_bagnold" in relation.missing
    away = fit_branches(table, PHI_J + 0.003, exps)["T_critical"]
    assert not away.determined and "within" in away.reason


def test_contact_number_locates_phi_j():
    """Z_nr = 4 + 3.5 (phi - phi_J)^(1/2) above phi_J (and below 4 under it), 0.5 % noise:
    the fit finds phi_J within three errors and a small error; without Z_nr, or with too
    few jammed phi, it says so."""
    import pandas as pd

    from shearjam.analysis.branches import fit_contact_number

    rng = np.random.default_rng(1)
    rows = []
    for phi in PHI_J + np.array([-0.01, -0.004, 0.002, 0.005, 0.01, 0.02, 0.03]):
        for rate in (1e-6, 1e-5):
            z = 4.0 + 3.5 * np.sqrt(phi - PHI_J) if phi > PHI_J else 3.9
            rows.append({"phi": phi, "rate": rate, "Z_nr": z + 0.005 * rng.standard_normal(),
                         "Z_nr_err": 0.005})
    df = pd.DataFrame(rows)
    fit = fit_contact_number(df, 2)
    assert fit.determined, fit.reason
    assert abs(fit.phi_j - PHI_J) <= 3 * fit.phi_j_err and fit.phi_j_err < 1e-3
    assert "no rattler-free" in fit_contact_number(df.drop(columns="Z_nr"), 2).reason
    few = fit_contact_number(df[df["phi"] < PHI_J + 0.006], 2)
    assert not few.determined and "the fit needs" in few.reason
