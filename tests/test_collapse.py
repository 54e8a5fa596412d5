"""Fits from data: the collapse recovers phi_J and the exponents of synthetic scaling data;
the viscosity and omega fits recover the laws their data were made with."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis import collapse
from shearjam.analysis.collapse import (
    InsufficientDataError,
    collapse_quality,
    fit_collapse,
    fit_omega_envelope,
    fit_viscosity,
)
from shearjam.analysis.fits import _viscosity_lines
from shearjam.analysis.theory import synthetic_table
from shearjam.errors import ConfigError

PHI_TRUE = 0.8430  # not the paper's 0.84285: the fit has to move phi_J
TRUE = {"phi_J": PHI_TRUE, "alpha": 2.5, "x_phi": 3.0, "y_phi": 1.0, "z_phi": 0.5,
        "x_gamma": 1.2, "y_gamma": 0.4, "z_gamma": 0.2}
TOL = {"phi_J": 1e-3, "alpha": 0.1}  # absolute; exponents: 0.05
OFFSETS = np.array([0.002, 0.004, 0.008, 0.015, 0.025, 0.04])


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    """6 phi on each side of phi_J, 7 rates over 3 decades, 3% multiplicative noise."""
    phis = np.concatenate([PHI_TRUE - OFFSETS[::-1], PHI_TRUE + OFFSETS])
    return synthetic_table(dim=2, phis=phis, phi_j=PHI_TRUE, noise=0.03, seed=11)


def assert_recovered(fit, names):
    for name in names:
        value, err = fit.params[name], fit.errors[name]
        assert math.isfinite(err) and err > 0, name
        assert abs(value - TRUE[name]) <= 4 * err, (name, value, err)
        assert abs(value - TRUE[name]) <= TOL.get(name, 0.05), (name, value)


@pytest.mark.parametrize("quantity,exponent", [("T", "x_phi"), ("S", "y_phi"),
                                               ("omega", "z_phi")])
def test_collapse_recovers_phi_j_and_exponents(table, quantity, exponent):
    fit = fit_collapse(table, quantity, dim=2, n_bootstrap=30, seed=1)
    rate_exponent = exponent.replace("phi", "gamma")
    assert set(fit.params) == {"phi_J", "alpha", exponent, rate_exponent}
    assert_recovered(fit, ["phi_J", "alpha", exponent, rate_exponent])
    assert fit.quality < 2.0 and fit.n_overlap > fit.n_points // 2
    assert fit.theory["phi_J"] == 0.84285 and fit.theory[exponent] == pytest.approx(TRUE[exponent])
    assert fit.n_bootstrap == 30
    json.dumps(fit.to_dict(), allow_nan=False)


def test_joint_collapse_shares_phi_j_and_alpha(table):
    fit = fit_collapse(table, ("T", "S", "omega"), dim=2, n_bootstrap=15, seed=2)
    assert_recovered(fit, ["phi_J", "alpha", "x_phi", "y_phi", "z_phi"])
    assert fit.quantities == ("T", "S", "omega")


def test_wrong_exponents_collapse_clearly_worse(table):
    good = collapse_quality(table, "S", 2, {"phi_J": PHI_TRUE})
    assert 0.3 < good.per_point < 2.0
    for wrong in ({"y_phi": 1.3}, {"alpha": 2.0}, {"phi_J": 0.839}):
        bad = collapse_quality(table, "S", 2, {"phi_J": PHI_TRUE, **wrong})
        assert bad.per_point > 10 * good.per_point, wrong
    # the paper's phi_J is close to the true one: still a reasonable collapse
    assert collapse_quality(table, "S", 2).per_point < 20 * good.per_point


def test_fixed_parameters_and_start_outside_its_gap(table):
    fit = fit_collapse(table, "S", dim=2, fix={"alpha": 2.5}, n_bootstrap=10,
                       initial={"phi_J": 0.8405})  # two gaps below the true phi_J
    assert fit.params["alpha"] == 2.5 and math.isnan(fit.errors["alpha"])
    assert fit.fixed == {"alpha": 2.5}
    assert fit.params["phi_J"] == pytest.approx(PHI_TRUE, abs=TOL["phi_J"])
    by_name = fit_collapse(table, "S", dim=2, fix=["phi_J", "alpha"], n_bootstrap=0,
                           initial={"phi_J": PHI_TRUE})
    assert by_name.params["phi_J"] == PHI_TRUE and by_name.n_bootstrap == 0
    assert by_name.params["y_phi"] == pytest.approx(1.0, abs=0.05)


def test_bootstrap_is_reproducible(table):
    a = fit_collapse(table, "omega", dim=2, n_bootstrap=5, seed=7)
    b = fit_collapse(table, "omega", dim=2, n_bootstrap=5, seed=7)
    assert a.errors == b.errors and a.params == b.params


@pytest.mark.parametrize("quantities,fixed", [
    (("T",), {}),
    (("omega",), {"alpha": 2.5}),
    (("T", "S"), {}),
    (("S",), {"phi_J": PHI_TRUE}),
])
def test_compiled_nelder_mead_takes_scipys_steps(table, quantities, fixed):
    """The fits' compiled minimiser against scipy's Nelder-Mead on the same objective, from
    starts inside and outside the optimum's phi_J gap and far from the true exponents (so
    that the paths reflect, expand, contract, shrink and meet the bounds): the same optimum
    to rounding. The objective itself is checked against the per-quantity HH sums of
    ``_joint_chi2``."""
    from scipy.optimize import minimize

    curves = collapse._load_curves(table, quantities, 2, 1e-3)
    names = ["phi_J", "alpha", *(collapse.PHI_EXPONENT[q] for q in quantities)]
    free = [n for n in names if n not in fixed]
    phis = curves[0][1].curve_phi
    intervals = ([(fixed["phi_J"],) * 2] if "phi_J" in fixed
                 else collapse._phi_j_intervals(phis, PHI_TRUE, 1))
    rng = np.random.default_rng(5)
    for interval in intervals:
        obj = collapse._Objective(curves, free, fixed, interval)
        for _ in range(3):
            start = {**{n: TRUE[n] * rng.uniform(0.5, 1.6) for n in names[1:]}, **fixed,
                     "phi_J": fixed.get("phi_J", rng.uniform(*interval))}
            params, value = obj.minimize([start])
            direct = collapse._joint_chi2(curves, params)
            if value < collapse._PENALTY:
                assert value == pytest.approx(direct.chi2 / direct.n_overlap, rel=1e-12)
            v0 = obj.to_vector(start)
            simplex = [v0] + [v0 + np.eye(len(free))[i] * collapse._STEP.get(n, 0.25)
                              * (1 if v0[i] < 0.5 or n != "phi_J" else -1)
                              for i, n in enumerate(free)]
            ref = minimize(obj, v0, method="Nelder-Mead", bounds=obj.bounds(),
                           options={"initial_simplex": np.array(simplex), "xatol": 1e-4,
                                    "fatol": 1e-6, "maxiter": 4000})
            assert value == pytest.approx(ref.fun, rel=1e-12, abs=0.0)
            expected = obj.to_params(ref.x)
            for n in free:
                assert params[n] == pytest.approx(expected[n], rel=1e-9, abs=1e-12), n


@pytest.mark.parametrize("kwargs,match", [
    ({"quantity": "P"}, "quantity"),
    ({"quantity": ("S", "S")}, "quantity"),
    ({"n_bootstrap": -1}, "n_bootstrap"),
    ({"fix": {"beta": 4}}, "fix"),
    ({"initial": {"y_gamma": 0.4}}, "initial"),
    ({"rel_err_floor": 0.0}, "rel_err_floor"),
    ({"dim": 3}, "dim = 3"),
])
def test_bad_fit_arguments(table, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        fit_collapse(table, **{"quantity": "S", "dim": 2, "n_bootstrap": 0, **kwargs})


def test_too_little_data_is_reported(table):
    two_phis = table[table["phi"].isin(sorted(table["phi"].unique())[5:7])]
    with pytest.raises(InsufficientDataError, match="at least 3"):
        fit_collapse(two_phis, "S", dim=2, n_bootstrap=0)
    with pytest.raises(InsufficientDataError, match="viscosity"):
        fit_viscosity(two_phis, dim=2)
    with pytest.raises(InsufficientDataError, match="omega"):
        fit_omega_envelope(two_phis, dim=2)


def test_curves_that_cannot_overlap_are_reported_not_fitted():
    """Two rates 0.18 decades apart and |Phi| a factor 2 apart: at alpha = 2.5 neighbouring
    scaled curves are 1.7 apart in log rate and 0.4 long, so no start overlaps a third of the
    points. The objective is flat (its overlap penalty) around every start, and the fit must
    say so rather than return its start values as a result."""
    phis = np.concatenate([PHI_TRUE - OFFSETS[::-1], PHI_TRUE + OFFSETS])
    short = synthetic_table(dim=2, phis=phis, phi_j=PHI_TRUE, rates=(1e-6, 1.5e-6),
                            noise=0.03, seed=2)
    assert collapse_quality(short, "T", dim=2).n_overlap < len(short) // 3
    with pytest.raises(InsufficientDataError, match=r"overlap it needs \(8 of 24 points"):
        fit_collapse(short, "T", dim=2, n_bootstrap=0, scan=0)


RESULTS = Path(__file__).resolve().parents[1] / "validation" / "results"
#: complete tiers of the validation campaign: 2D N = 1000 at 1e-3 .. 1e-5 (p01), 5e-6 and
#: 2e-6 (p02), 1e-6 (p03); 4D N = 2000 at 1e-3 .. 2e-5 (p09)
FAST, MID, SLOW = "p01-2d-lin-N1000-fast", "p02-2d-lin-N1000-mid", "p03-2d-lin-N1000-1e-6"
FAST_4D = "p09-4d-lin-N2000-fast"


@pytest.mark.parametrize("tiers, dim, rate_max, touching, limited", [
    ((FAST, MID, SLOW), 2, 2e-6, True, True),
    ((FAST_4D,), 4, 5e-5, True, False),
    ((FAST, MID, SLOW), 2, 1e-5, False, False),
])
def test_the_overlap_limit_flag_means_the_limit_sets_the_fit(monkeypatch, tiers, dim,
                                                             rate_max, touching, limited):
    """On measured data: a fit is flagged when the overlap limit sets it, not merely when it
    overlaps exactly the required number. With a fifth of the points required to overlap
    instead of a third, a flagged fit moves (fewer overlapping points, x_phi changed by more
    than 0.3); a touching but unflagged one and a free one stay where they are."""
    from shearjam.analysis.fits import clean_table, load_table

    table = pd.concat([clean_table(load_table(RESULTS / f"v01-{t}.csv")) for t in tiers])
    rows = table[table["rate"] <= rate_max * (1 + 1e-9)]
    fit = fit_collapse(rows, "T", dim=dim, n_bootstrap=0)
    assert (fit.n_overlap == collapse.required_overlap(fit.n_points)) is touching
    assert fit.at_overlap_limit is limited
    assert fit.to_dict()["at_overlap_limit"] is limited
    if limited:  # the limit, not the data, sets them: no value, and why
        assert set(fit.undetermined) == set(fit.params)
        assert all(math.isnan(v) for v in fit.params.values())
    monkeypatch.setattr(collapse, "required_overlap", lambda n: max(3, n // 5))
    relaxed = fit_collapse(rows, "T", dim=dim, n_bootstrap=0)
    moved = abs(relaxed.optimum["x_phi"] - fit.optimum["x_phi"])
    if limited:
        assert relaxed.n_overlap < fit.n_overlap and moved > 0.3
    else:
        assert relaxed.n_overlap == fit.n_overlap and moved < 1e-3


def bagnold_table(law, phis, rates=(1e-6, 1e-5, 1e-4), noise=0.03, seed=0) -> pd.DataFrame:
    """S = rate^2 law(phi) with multiplicative noise: purely Bagnold data."""
    rng = np.random.default_rng(seed)
    rows = []
    for phi in phis:
        for rate in rates:
            s = rate**2 * law(phi) * math.exp(noise * rng.standard_normal())
            rows.append({"dim": 2, "phi": phi, "rate": rate, "S": s, "S_err": noise * s})
    return pd.DataFrame(rows)


def test_viscosity_prefers_the_power_law_on_beta4_data(table):
    fit = fit_viscosity(table, dim=2, phi_j=PHI_TRUE)
    assert fit.preferred in ("power", "power_beta4")
    assert fit.delta_aic["inverse"] > 10
    power = fit.models["power"]
    assert power.params["beta"] == pytest.approx(4.0, abs=max(4 * power.errors["beta"], 0.05))
    assert power.params["beta"] == pytest.approx(4.0, abs=0.2)
    assert power.params["phi_J"] == pytest.approx(PHI_TRUE, abs=1e-3)
    assert fit.models["inverse"].chi2_per_dof > 10 * fit.models["power_beta4"].chi2_per_dof
    assert fit.n_beyond_phi_c > 0
    json.dumps(fit.to_dict(), allow_nan=False)


def test_viscosity_on_clean_power_and_inverse_laws():
    phis = np.linspace(0.70, 0.80, 8)
    power = fit_viscosity(bagnold_table(lambda p: 1e-3 * (0.83 - p) ** -4.0, phis), phi_j=0.83)
    assert power.preferred in ("power", "power_beta4")
    assert power.models["power"].params["beta"] == pytest.approx(4.0, abs=0.3)
    inverse = fit_viscosity(bagnold_table(lambda p: 5.0 / (0.82 - p), phis), phi_j=0.83)
    # the free power law contains C/(phi_c - phi) (beta = 1): either may win, not beta = 4
    assert inverse.delta_aic["inverse"] < 4 and inverse.delta_aic["power_beta4"] > 10
    free = inverse.models["power"]
    assert free.params["beta"] == pytest.approx(1.0, abs=4 * free.errors["beta"])
    assert inverse.models["inverse"].params["phi_c"] == pytest.approx(0.82, abs=2e-3)
    assert inverse.models["inverse_restricted"].n_points == len(phis)


def test_viscosity_at_one_rate_and_bad_arguments(table):
    one = fit_viscosity(table, dim=2, phi_j=PHI_TRUE, rate=table["rate"].min())
    assert (one.points["n_rates"] == 1).all() and len(one.points) == 6
    with pytest.raises(ConfigError, match="rtol"):
        fit_viscosity(table, dim=2, rtol=-1)
    with pytest.raises(ConfigError, match="p_min"):
        fit_viscosity(table, dim=2, p_min=1.5)
    with pytest.raises(ConfigError, match="phi_J"):
        fit_viscosity(table.assign(dim=5), dim=5)


def test_omega_envelope_exponent(table):
    env = fit_omega_envelope(table, dim=2, phi_j=PHI_TRUE)
    z, err = env.fit.params["z_phi"], env.fit.errors["z_phi"]
    assert abs(z - 0.5) <= max(4 * err, 0.02) and abs(z - 0.5) < 0.06
    assert env.fit.theory["z_phi"] == pytest.approx(0.5)
    assert (env.points["phi"] > PHI_TRUE).all()
    free = fit_omega_envelope(table, dim=2, phi_j=PHI_TRUE, fit_phi_j=True)
    assert free.fit.params["phi_J"] < env.points["phi"].min()
    json.dumps(env.to_dict(), allow_nan=False)


def test_viscosity_plateau_averages_seeds_and_leaves_out_what_it_cannot_show():
    """Bagnold data B(phi) = (0.83 - phi)^-4 at 3 rates, exact values, 3 % errors, then:
    one phi's lowest rate run from three seeds (they average: the plateau holds), one phi's
    lowest rate moved up by 80 % (the rates disagree) and one phi's errors set to 40 %
    (too imprecise to show a plateau)."""
    phis = np.round(np.linspace(0.76, 0.80, 6), 6)
    table = bagnold_table(lambda p: (0.83 - p) ** -4.0, phis, noise=0.0)
    table["S_err"] = 0.03 * table["S"]
    lowest = table["rate"] == table["rate"].min()
    # three seeds at phi[0]'s lowest rate, 0.7, 1.0 and 1.3 times the law: mean = the law,
    # standard error of the mean 0.3 / sqrt(3) = 17 % > the combined 3 % / sqrt(3)
    seed_rows = table[lowest & (table["phi"] == phis[0])]
    table = table[~(lowest & (table["phi"] == phis[0]))]
    seeds = pd.concat([seed_rows.assign(S=seed_rows["S"] * f, S_err=0.03 * seed_rows["S"] * f)
                       for f in (0.7, 1.0, 1.3)])
    table = pd.concat([table, seeds], ignore_index=True)
    table.loc[(table["phi"] == phis[1]) & (table["rate"] == table["rate"].min()), "S"] *= 1.8
    table.loc[table["phi"] == phis[2], "S_err"] = 0.4 * table["S"]

    fit = fit_viscosity(table, dim=2, phi_j=0.83)
    pts = fit.points.set_index("phi")
    assert sorted(pts.index) == [phis[0], *phis[3:]]
    law0 = (0.83 - phis[0]) ** -4.0
    assert pts.loc[phis[0], "value"] == pytest.approx(law0, rel=1e-9)
    assert pts.loc[phis[0], "seeds"] == 3
    assert pts.loc[phis[0], "err"] == pytest.approx(law0 * 0.3 / math.sqrt(3), rel=1e-9)
    left = fit.left_out.set_index("phi")
    assert sorted(left.index) == list(phis[1:3])
    assert "against" in left.loc[phis[1], "reason"]
    assert "40 %" in left.loc[phis[2], "reason"]
    assert fit.models["power"].params["beta"] == pytest.approx(4.0, abs=0.05)
    json.dumps(fit.to_dict(), allow_nan=False)
    # the summary of `shearjam analyze` names them too
    summary = "\n".join(_viscosity_lines(fit.to_dict(), 4.0))
    assert "left out, not on a plateau: phi = 0.768 (" in summary and "phi = 0.776 (" in summary

    # with only three phi left the fit stops, and says which phi were left out and why
    with pytest.raises(InsufficientDataError, match=r"found 3 \(not on a plateau: phi = 0.768"):
        fit_viscosity(table[table["phi"] <= phis[4]], dim=2, phi_j=0.83)
    with pytest.raises(ConfigError, match="max_rel_err"):
        fit_viscosity(table, dim=2, phi_j=0.83, max_rel_err=0)


def test_a_noisy_lowest_rate_checks_the_plateau_and_the_next_rate_gives_its_value():
    """Bagnold data at 4 rates, 3 % errors; at three phi the lowest rate is too noisy to be
    the value (40 % errors): where it agrees, the phi stays on its plateau with the value of
    the next rate (a lower rate that agrees must not take it off, as it did before);
    where it is 3 times off, the phi is left out, and the reason names that rate; where it
    agrees but the rates above the next one do not (S/rate^2 still rising), it does not make
    the second rate of a plateau (as it did before), and the phi is left out too."""
    phis = np.round(np.linspace(0.76, 0.80, 6), 6)
    rates = (1e-6, 2e-6, 1e-5, 1e-4)
    table = bagnold_table(lambda p: (0.83 - p) ** -4.0, phis, rates=rates, noise=0.0)
    table["S_err"] = 0.03 * table["S"]
    lowest = table["rate"] == 1e-6
    table.loc[lowest & (table["phi"] == phis[0]), "S"] *= 1.2
    table.loc[lowest & (table["phi"] == phis[1]), "S"] *= 3.0
    table.loc[(table["rate"] >= 1e-5) & (table["phi"] == phis[2]), "S"] *= 0.3
    noisy = lowest & table["phi"].isin(phis[:3])
    table.loc[noisy, "S_err"] = 0.4 * table.loc[noisy, "S"]

    fit = fit_viscosity(table, dim=2, phi_j=0.83)
    pts = fit.points.set_index("phi")
    assert sorted(pts.index) == [phis[0], *phis[3:]]
    assert pts.loc[phis[0], "rate"] == 2e-6 and pts.loc[phis[0], "n_rates"] == 3
    assert pts.loc[phis[0], "value"] == pytest.approx((0.83 - phis[0]) ** -4.0, rel=1e-9)
    assert (pts.loc[list(phis[3:]), "rate"] == 1e-6).all()
    left_out = fit.left_out.set_index("phi")["reason"]
    assert "at 1e-06 against" in left_out[phis[1]] and "at 2e-06" in left_out[phis[1]]
    assert "at 1e-05 against" in left_out[phis[2]] and "at 2e-06" in left_out[phis[2]]
    assert fit.models["power"].params["beta"] == pytest.approx(4.0, abs=0.05)


def test_a_better_optimum_beyond_the_limits_way_is_taken():
    """p01's rows up to 5e-5, T: the search with the overlap limit stops where exactly the
    required 10 points overlap; the search with half that limit passes through fewer
    overlaps to a better optimum that still overlaps enough (11), and that is the fit."""
    from shearjam.analysis.fits import clean_table, load_table

    rows = clean_table(load_table(RESULTS / f"v01-{FAST}.csv"))
    rows = rows[rows["rate"] <= 5e-5 * (1 + 1e-9)]
    fit = fit_collapse(rows, "T", dim=2, n_bootstrap=0)
    curves = collapse._load_curves(rows, ("T",), 2, 1e-3)
    start = {"phi_J": 0.84285, "alpha": 2.5, "x_phi": 3.0}
    intervals = collapse._phi_j_intervals(curves[0][1].curve_phi, start["phi_J"], 2)
    strict, strict_value, _ = collapse._search(curves, list(start), {}, intervals, [start])
    need = collapse.required_overlap(fit.n_points)
    assert collapse._joint_chi2(curves, strict).n_overlap == need
    assert fit.n_overlap > need and not fit.at_overlap_limit
    assert fit.chi2 / fit.n_overlap < strict_value


def test_joint_fit_with_a_correction_to_scaling_recovers_the_exponents():
    """T and S made with the theory's exponents and phi_J times exp(c |Phi|) (c = 8 for T,
    -6 for S), 3 % noise (the real data's level): the plain joint fit is pulled off its
    exponents by many errors; with the correction term it recovers phi_J, alpha and the
    |Phi| exponents within three errors."""
    phis = np.concatenate([PHI_TRUE - OFFSETS[::-1], PHI_TRUE + OFFSETS])
    df = synthetic_table(dim=2, phis=phis, rates=np.geomspace(5e-7, 5e-5, 6), phi_j=PHI_TRUE,
                         noise=0.03, seed=3)
    distance = np.abs(df["phi"] - PHI_TRUE)
    for q, c in (("T", 8.0), ("S", -6.0)):
        df[q] = df[q] * np.exp(c * distance)
    plain = fit_collapse(df, ["T", "S"], 2, n_bootstrap=20)
    assert max(abs(plain.params[n] - TRUE[n]) / plain.errors[n] for n in ("x_phi", "y_phi")) > 4
    fit = fit_collapse(df, ["T", "S"], 2, n_bootstrap=20, correction=True)
    assert fit.determined, fit.undetermined
    assert abs(fit.params["phi_J"] - PHI_TRUE) <= max(3 * fit.errors["phi_J"], 1e-3)
    for name in ("alpha", "x_phi", "y_phi"):
        assert abs(fit.params[name] - TRUE[name]) <= 3 * fit.errors[name], name
        assert fit.errors[name] < 0.15, name
    assert fit.params["corr_T"] > 0 > fit.params["corr_S"]
    assert fit.quality < plain.quality


def test_point_resampling_bootstrap_sees_scatter_beyond_the_stated_errors(table):
    """Errors stated 5x too small: the parametric bootstrap believes them, resampling the
    points sees the real scatter, so its errors come out several times larger."""
    small = table.assign(T_err=table["T_err"] / 5, S_err=table["S_err"] / 5)
    parametric = fit_collapse(small, "S", 2, fix=["phi_J"], n_bootstrap=30)
    points = fit_collapse(small, "S", 2, fix=["phi_J"], n_bootstrap=30, bootstrap="points")
    assert points.errors["y_phi"] > 2.5 * parametric.errors["y_phi"]
    assert abs(points.params["y_phi"] - TRUE["y_phi"]) <= 4 * points.errors["y_phi"]
    with pytest.raises(ConfigError, match="bootstrap"):
        fit_collapse(table, "S", 2, bootstrap="jackknife")
