"""Scaling theory: the solved exponents, the scaling variables and the model crossovers."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.analysis.theory import (
    PAPER_AMPLITUDES,
    PHI_J,
    Amplitudes,
    Exponents,
    closed_form_exponents,
    derived_exponents,
    exponents,
    model_scaling_function,
    relations,
    scale,
    scaling_limits,
    synthetic_table,
)
from shearjam.errors import ConfigError

NAMES = ("x_phi", "x_gamma", "y_phi", "y_gamma", "z_phi", "z_gamma")


def as_array(e: Exponents) -> np.ndarray:
    return np.array([getattr(e, n) for n in NAMES])


@pytest.mark.parametrize("delta", [0.5, 1.0, 1.5, 2.0, 2.5])
def test_solver_matches_closed_forms(delta):
    solved, closed = exponents(delta), closed_form_exponents(delta)
    np.testing.assert_allclose(as_array(solved), as_array(closed), rtol=0, atol=1e-10)
    assert np.max(np.abs(relations(as_array(solved), delta))) < 1e-12


def test_paper_linear_spring_values():
    e = exponents(1.0)
    np.testing.assert_allclose(as_array(e), [3, 6 / 5, 1, 2 / 5, 1 / 2, 1 / 5], atol=1e-12)
    assert e.as_dict() == pytest.approx({**dict(zip(NAMES, as_array(e), strict=True)),
                                         "alpha": 2.5})


@settings(max_examples=25, deadline=None)
@given(st.floats(min_value=0.01, max_value=50.0))
def test_ratios_all_equal(delta):
    e = exponents(delta)
    alpha = (delta + 4) / 2
    assert e.alpha == pytest.approx(alpha, rel=1e-9)
    assert e.y_phi / e.y_gamma == pytest.approx(alpha, rel=1e-9)
    assert e.z_phi / e.z_gamma == pytest.approx(alpha, rel=1e-9)
    np.testing.assert_allclose(as_array(e), as_array(closed_form_exponents(delta)), rtol=1e-9)


def test_closed_forms_satisfy_the_relations():
    for delta in (0.3, 1.0, 1.5, 7.0):
        assert np.max(np.abs(relations(as_array(closed_form_exponents(delta)), delta))) < 1e-12


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, 1e-6, 1e308, "1", None, True])
def test_bad_delta_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="delta"):
        exponents(bad)
    with pytest.raises(ConfigError, match="delta"):
        closed_form_exponents(bad)


@pytest.mark.parametrize("delta", [1e-3, 1e3])
def test_solver_reaches_the_ends_of_its_range_without_warnings(delta):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        solved = exponents(delta)
    np.testing.assert_allclose(as_array(solved), as_array(closed_form_exponents(delta)),
                               rtol=1e-9)


def test_derived_consequences():
    for delta in (0.5, 1.0, 1.5):
        assert derived_exponents(exponents(delta))["bagnold_viscosity"] == pytest.approx(-4)
    d = derived_exponents(exponents(1.0))
    assert d["viscosity_plateau"] == pytest.approx(-8 / 5)
    assert (d["T_critical"], d["S_critical"], d["omega_critical"]) == pytest.approx(
        (6 / 5, 2 / 5, 1 / 5))
    assert d["omega_jammed"] == pytest.approx(0.5)


def test_tables_of_the_paper():
    assert PHI_J == {2: 0.84285, 3: 0.64455, 4: 0.4615}
    assert PAPER_AMPLITUDES[2] == Amplitudes(0.0125, 7.17, 0.025, 0.035, 0.05, 0.3)
    assert PAPER_AMPLITUDES[4].of("T") == (0.015, 1.6275)


def test_scaling_limits_and_model_functions():
    e = exponents(1.0)
    lim = scaling_limits(e)
    assert lim["T"] == pytest.approx({"-": 2, "+": 1, "inf": 1.2})
    assert lim["S"] == pytest.approx({"-": 2, "+": 0, "inf": 0.4})
    assert lim["omega"] == pytest.approx({"-": 1, "+": 0, "inf": 0.2})
    for q in ("T", "S", "omega"):
        for branch in "+-":
            small = model_scaling_function(np.array([1e-8, 1e-7]), q, branch, e)
            large = model_scaling_function(np.array([1e8, 1e9]), q, branch, e)
            assert math.log10(small[1] / small[0]) == pytest.approx(lim[q][branch], abs=1e-6)
            assert math.log10(large[1] / large[0]) == pytest.approx(lim[q]["inf"], abs=1e-6)
            assert small[0] == pytest.approx(1e-8 ** lim[q][branch], rel=1e-6)  # unit prefactor
    with pytest.raises(ConfigError, match="branch"):
        model_scaling_function(np.ones(2), "S", "x", e)
    with pytest.raises(ConfigError, match="quantity"):
        model_scaling_function(np.ones(2), "P", "+", e)


def test_scale_columns_and_values():
    df = synthetic_table(dim=2, noise=0.0)
    out = scale(df)
    assert len(out) == len(df) and "Phi" not in df.columns  # a copy
    row = out.iloc[3]
    Phi = row["phi"] - PHI_J[2]
    amp = PAPER_AMPLITUDES[2]
    assert row["Phi"] == pytest.approx(Phi)
    assert row["branch"] == ("+" if Phi > 0 else "-")
    assert row["x_S"] == pytest.approx(amp.s * row["rate"] / abs(Phi) ** 2.5)
    assert row["y_S"] == pytest.approx(row["S"] / (amp.A_S * abs(Phi)))
    assert row["x_T"] == pytest.approx(amp.t * row["rate"] / abs(Phi) ** 2.5)
    assert row["y_w"] == pytest.approx(row["omega"] / (amp.A_w * abs(Phi) ** 0.5))
    assert row["y_S_err"] == pytest.approx(row["S_err"] / (amp.A_S * abs(Phi)))
    # noise-free synthetic data lie exactly on the model scaling functions
    e = exponents(1.0)
    for branch, g in out.groupby("branch"):
        np.testing.assert_allclose(g["y_S"], model_scaling_function(g["x_S"], "S", branch, e),
                                   rtol=1e-12)


def test_scale_at_phi_j_and_unknown_dimension():
    df = pd.DataFrame({"dim": [2, 2], "phi": [PHI_J[2], 0.85], "rate": [1e-5, 1e-5],
                       "S": [1e-4, 2e-4]})
    out = scale(df)
    assert list(out["branch"]) == ["0", "+"]
    assert np.isnan(out["x_S"].iloc[0]) and np.isfinite(out["x_S"].iloc[1])
    assert "x_T" not in out.columns  # only quantities present are scaled
    five = df.assign(dim=5)
    with pytest.raises(ConfigError, match="phi_J"):
        scale(five)
    out5 = scale(five, phi_j={5: 0.3})  # unit amplitudes for a dimension the paper lacks
    assert out5["y_S"].iloc[1] == pytest.approx(2e-4 / (0.85 - 0.3))
    with pytest.raises(ConfigError, match="rate"):
        scale(df.drop(columns="rate"))
