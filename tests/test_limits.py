"""analysis.limits on synthetic flow curves with known limits, and their figures."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import same_color

from shearjam.analysis import limits, plots
from shearjam.analysis.collapse import InsufficientDataError

PHI_J = 0.84285


def _rows(n: int = 1000, beta: float = 4.0, delta: float = 1.0, y_gamma: float = 0.4,
          rel_err: float = 0.02) -> pd.DataFrame:
    """S = B |Phi|^-beta rate^2 below phi_J (a Bagnold plateau at every rate), S = Phi^delta
    above (a yield stress), S = rate^y_gamma at phi_J; P = S / mu(Phi)."""
    rows = []
    rates = [1e-6, 2e-6, 5e-6, 1e-5]
    for phi in PHI_J + np.array([-0.03, -0.02, -0.01, -0.005, 0.0, 0.005, 0.01, 0.02]):
        for rate in rates:
            Phi = phi - PHI_J
            if Phi < -1e-9:
                s = 1e-3 * abs(Phi) ** -beta * rate**2
            elif Phi > 1e-9:
                s = Phi**delta
            else:
                s = rate**y_gamma
            p = s / (0.1 - 2 * Phi)
            rows.append({"dim": 2, "n": n, "phi": round(float(phi), 6), "rate": rate,
                         "seed": 0, "S": s, "S_err": rel_err * s, "P": p,
                         "P_err": rel_err * p})
    return pd.DataFrame(rows)


def test_fig2b_power_law_at_phi_j_fits_and_inverse_counts_points_beyond_phi_c():
    f = limits.fig2b(_rows(), 2, PHI_J)
    assert f.phi_c == 0.835 and f.phi_c_source == "the paper's value"
    assert f.power.chi2_per_dof < 1e-6  # the data are exactly B|Phi|^-4
    assert f.power.params["beta"] == 4.0 and f.power.params["phi_J"] == PHI_J
    assert f.inverse is not None and f.inverse.chi2_per_dof > 1.0
    # phi = 0.83785 (Phi = -0.005) lies above 0.835: finite, where the inverse law diverged
    assert f.n_beyond_phi_c == 1
    assert f.rows_beyond_phi_c == 4
    assert set(f.to_dict()) >= {"inverse", "power", "n_beyond_phi_c"}


def test_fig2b_needs_three_plateaus_and_a_phi_c():
    rows = _rows()
    with pytest.raises(InsufficientDataError):
        limits.fig2b(rows[rows["phi"] > PHI_J - 0.015], 2, PHI_J)
    with pytest.raises(InsufficientDataError):
        limits.fig2b(rows.assign(dim=3), 3, 0.64455)


def test_local_rate_exponents_recover_the_three_branches():
    local = limits.local_rate_exponents(_rows(), "S")
    t = local.table
    assert np.allclose(t[t["phi"] < PHI_J - 1e-6]["slope"], 2.0)
    assert np.allclose(t[t["phi"] > PHI_J + 1e-6]["slope"], 0.0, atol=1e-12)
    assert np.allclose(t[(t["phi"] - PHI_J).abs() < 1e-6]["slope"], 0.4)
    assert local.pairs()[0] == (1e-6, 2e-6)
    assert (t["err"] > 0).all()


def test_yield_stress_and_friction():
    yf = limits.yield_and_friction(_rows(delta=1.5), PHI_J, 1.5)
    assert yf.yield_points["on_plateau"].all() and len(yf.yield_points) == 3
    assert yf.fit.determined and yf.fit.exponent == pytest.approx(1.5, abs=1e-9)
    fr = yf.friction
    assert np.allclose(fr["S_over_P"], 0.1 - 2 * fr["Phi"])
    assert (fr["err"] > 0).all()


def test_bagnold_beta_by_size_per_phi_j():
    rows = pd.concat([_rows(1000, beta=4.0), _rows(4000, beta=3.0)])
    bb = limits.bagnold_beta_by_size(rows, 2, {"paper": PHI_J, "lower": PHI_J - 0.001},
                                     select_at=PHI_J)
    t = bb.table
    at = t[t["phi_j_label"] == "paper"]
    assert np.allclose(at[at["n"] == 1000]["beta"], 4.0)
    assert np.allclose(at[at["n"] == 4000]["beta"], 3.0)
    # measured from a lower phi_J the same points give another effective exponent
    low = t[(t["phi_j_label"] == "lower") & (t["n"] == 1000)]
    assert len(low) == 3 and not np.allclose(low["beta"], 4.0)
    assert set(bb.plateaus["n"]) == {1000, 4000}


def _lines_within_axes(fig) -> None:
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), float)
            if y.size > 2:  # curves, not axhline / axvline
                y = y[np.isfinite(y)]
                assert (y <= hi * (1 + 1e-9)).all() and (y >= lo * (1 - 1e-9) - 1e-12).all()


def test_figures_draw_and_stay_on_their_axes():
    rows = pd.concat([_rows(1000), _rows(4000)])
    f = limits.fig2b(rows[rows["n"] == 1000], 2, PHI_J)
    fig = plots.fig2b_figure(f)
    _lines_within_axes(fig)
    ax = fig.axes[0]
    assert "units" in ax.get_ylabel() and "dimensionless" in ax.get_xlabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("0.835" in s for s in labels)
    fig = plots.local_exponent_figure(limits.local_rate_exponents(rows, "S"),
                                      {"paper": PHI_J}, {"Bagnold, 2": 2.0})
    assert [a.get_title() for a in fig.axes] == ["N = 1000", "N = 4000"]
    yf = limits.yield_and_friction(rows, PHI_J, 1.0)
    fig = plots.yield_friction_figure(yf)
    _lines_within_axes(fig)
    bb = limits.bagnold_beta_by_size(rows, 2, {"paper": PHI_J})
    fig = plots.bagnold_beta_figure(bb, 4.0, (5.0, 0.4))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(s.startswith("N = 1000") for s in labels)
    assert any(s.startswith("N = 4000") for s in labels)


def test_viscosity_a_draws_the_fits_over_their_points_only():
    from shearjam.analysis.collapse import fit_viscosity

    rows = _rows()
    rows = pd.concat([rows, rows.assign(seed=1)])
    vf = fit_viscosity(rows, 2, phi_j=PHI_J)
    fig_a, _ = plots.viscosity_figures(rows, 2, vf)
    fitted = PHI_J - vf.points["phi"]
    for line in fig_a.axes[0].get_lines():
        x = np.asarray(line.get_xdata(), float)
        if line.get_linestyle() in ("-", "--") and same_color(line.get_color(), "k"):
            assert x.min() >= fitted.min() * (1 - 1e-9)
            assert x.max() <= fitted.max() * (1 + 1e-9)
    assert math.isfinite(fig_a.axes[0].get_ylim()[1])
