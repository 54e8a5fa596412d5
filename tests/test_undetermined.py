"""Fits that the data cannot determine say so: each way a collapse or a model fit can leave a
parameter undetermined, hit with synthetic data built for it (the parameter is NaN in the
API, null in fits.json, 'not determined (why)' in the text), and well-determined fits that
keep their values."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.collapse import (
    _fit_model,
    collapse_quality,
    fit_collapse,
    fit_omega_envelope,
    fit_viscosity,
)
from shearjam.analysis.fits import _summary_text, _viscosity_lines, analyze_table
from shearjam.analysis.theory import Exponents, exponents, synthetic_table
from shearjam.demo import _fit_lines

PHI_TRUE = 0.8430
OFFSETS = np.array([0.002, 0.004, 0.008, 0.015, 0.025, 0.04])


def around(offsets, phi_j: float = PHI_TRUE) -> np.ndarray:
    offsets = np.asarray(offsets)
    return np.concatenate([phi_j - offsets[::-1], phi_j + offsets])


def phi_blind(offsets, seed: int) -> pd.DataFrame:
    """S = rate^0.5 (3 % noise) at every phi: nothing in these data depends on phi, so
    nothing locates phi_J or sets alpha."""
    base = synthetic_table(dim=2, phis=around(offsets), phi_j=PHI_TRUE,
                           rates=np.geomspace(1e-6, 1e-4, 5), noise=0.03, seed=1)
    rng = np.random.default_rng(seed)
    s = base["rate"] ** 0.5 * np.exp(0.03 * rng.standard_normal(len(base)))
    return base.assign(S=s, S_err=0.03 * s)


def assert_not_determined(fit, names, reason: str) -> None:
    """The names are undetermined (NaN, with a reason containing ``reason`` for the first),
    and the JSON form has null for them, the reason beside."""
    assert set(names) <= set(fit.undetermined), fit.undetermined
    assert reason in fit.undetermined[names[0]], fit.undetermined[names[0]]
    assert not fit.determined
    d = fit.to_dict()
    json.dumps(d, allow_nan=False)
    for n in names:
        assert math.isnan(fit.params[n]) and math.isnan(fit.errors[n])
        assert d["params"][n] is None and d["errors"][n] is None
        assert d["undetermined"][n] == fit.undetermined[n]


# --- the collapse -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def determined_fit():
    table = synthetic_table(dim=2, phis=around(OFFSETS), phi_j=PHI_TRUE, noise=0.03, seed=11)
    return fit_collapse(table, "S", dim=2, n_bootstrap=10, seed=1)


def test_a_well_determined_collapse_keeps_every_value(determined_fit):
    fit = determined_fit
    assert fit.determined and fit.undetermined == {} and fit.quality_theory_undetermined == ""
    for n, v in fit.params.items():
        assert math.isfinite(v) and math.isfinite(fit.errors[n]) and fit.errors[n] > 0, n
        assert v == fit.optimum[n]
    assert fit.params["phi_J"] == pytest.approx(PHI_TRUE, abs=1e-3)
    assert math.isfinite(fit.quality_theory)
    text = "\n".join(_fit_lines("fit", fit.to_dict(), exponents(1.0)))
    assert "not determined" not in text and "not a meaningful" not in text
    assert f"phi_J = {fit.params['phi_J']:.4g} +- " in text


def test_phi_j_outside_the_data_range_is_not_determined():
    """Every phi above the true phi_J: the fit puts phi_J below the lowest curve."""
    above = synthetic_table(dim=2, phis=PHI_TRUE + OFFSETS, phi_j=PHI_TRUE, noise=0.03, seed=3)
    fit = fit_collapse(above, "S", dim=2, n_bootstrap=0)
    assert fit.optimum["phi_J"] < above["phi"].min()
    assert_not_determined(fit, ["phi_J", "alpha", "y_phi", "y_gamma"],
                          "outside the data's phi range")
    assert "measured from phi_J" in fit.undetermined["alpha"]


def test_phi_j_pressed_against_a_curve_is_not_determined():
    """Searched in one gap two below the true phi_J (scan = 0): the fit presses phi_J against
    the curve above it, the bound of that search."""
    table = synthetic_table(dim=2, phis=around(OFFSETS), phi_j=PHI_TRUE, noise=0.03, seed=3)
    fit = fit_collapse(table, "S", dim=2, n_bootstrap=0, initial={"phi_J": 0.8365}, scan=0)
    assert fit.phi_j_interval == pytest.approx((0.835, 0.839))
    assert_not_determined(fit, ["phi_J", "alpha", "y_phi"],
                          "presses it against the curve at phi = 0.839")


def test_a_collapse_set_by_the_overlap_limit_determines_nothing():
    """On phi-blind data the fit pushes the curves apart as far as the overlap limit lets it."""
    fit = fit_collapse(phi_blind([0.004, 0.015], seed=0), "S", dim=2, n_bootstrap=0)
    assert fit.at_overlap_limit
    assert_not_determined(fit, ["phi_J", "alpha", "y_phi", "y_gamma"], "overlap limit")


def test_too_few_overlapping_points_for_the_parameters():
    """The demo --quick grid (4 phi, 3 high rates), synthetic: the S collapse reaches the
    overlap it needs on 4 points, too few for 3 free parameters."""
    quick = synthetic_table(dim=2, phis=[0.80, 0.82, 0.86, 0.88], rates=[1e-3, 3e-3, 1e-2],
                            noise=0.03, seed=2)
    fit = fit_collapse(quick, "S", dim=2, n_bootstrap=0)
    assert fit.n_overlap == 4 and not fit.at_overlap_limit
    assert_not_determined(fit, ["phi_J", "alpha", "y_phi", "y_gamma"],
                          "only 4 points overlap another curve for 3 free parameters")
    # the demo's summary of the joint fit on this grid says it means nothing
    joint = fit_collapse(quick, ("T", "S", "omega"), dim=2, n_bootstrap=0)
    assert not joint.determined
    text = "\n".join(_fit_lines("joint", joint.to_dict(), exponents(1.0)))
    assert "not a meaningful fit: the data do not determine phi_J" in text
    assert "+-" not in text


def test_an_error_that_spans_the_whole_range_is_not_determined():
    """alpha fixed, phi_J free on phi-blind data: the bootstrap scatters phi_J over the
    whole range of the data's phis."""
    fit = fit_collapse(phi_blind([0.004, 0.01, 0.015], seed=1), "S", dim=2, n_bootstrap=30,
                       seed=1, fix={"alpha": 2.5})
    assert_not_determined(fit, ["phi_J", "y_phi", "y_gamma"],
                          "is that of a value spread evenly over its whole range 0.828 .. 0.858")
    assert fit.params["alpha"] == 2.5  # fixed: never undetermined


def test_a_collapse_quality_without_overlap_is_na_never_zero():
    table = synthetic_table(dim=2, phis=around(OFFSETS), phi_j=PHI_TRUE,
                            rates=(1e-6, 1.01e-6), noise=0.03, seed=3)
    none = collapse_quality(table, "S", dim=2)
    assert none.n_overlap == 0 and math.isnan(none.quality) and math.isnan(none.per_point)
    assert none.to_dict()["quality"] is None
    assert none.undetermined == "none of the 24 points overlaps another curve of its branch"
    # rates a factor 3.5 apart: only the curves nearest phi_J reach each other
    short = synthetic_table(dim=2, phis=around(OFFSETS), phi_j=PHI_TRUE,
                            rates=(1e-6, 3.5e-6), noise=0.03, seed=2)
    few = collapse_quality(short, "T", dim=2)
    assert few.n_overlap == 4 and math.isfinite(few.per_point) and math.isnan(few.quality)
    assert few.undetermined == ("only 4 of 24 points overlap another curve of their branch; "
                                "a collapse needs 8")


def test_a_fit_whose_paper_values_overlap_nothing_has_no_paper_quality():
    """Data with alpha = 0.3 at rates half a decade wide: at the paper's alpha = 2.5 no two
    curves meet, so the fit's quality_theory is n/a (it was 0.0 before)."""
    exps = Exponents(3.0, 1.2, 0.3, 1.0, 0.5, 0.2)
    table = synthetic_table(dim=2, phis=around([0.002, 0.004, 0.008, 0.016]), phi_j=PHI_TRUE,
                            rates=np.geomspace(1e-5, 3e-5, 4), exps=exps, noise=0.03, seed=2)
    fit = fit_collapse(table, "S", dim=2, n_bootstrap=0)
    assert fit.n_overlap_theory == 0 and math.isnan(fit.quality_theory)
    assert "none of the 32 points" in fit.quality_theory_undetermined
    d = fit.to_dict()
    assert d["quality_theory"] is None
    text = "\n".join(_fit_lines("fit", d, exponents(1.0)))
    assert "paper's values n/a (none of the 32 points" in text


def test_every_printer_says_not_determined(tmp_path):
    """analyze_table on one-sided data: summary.txt, fits.csv and fits.json carry no phi_J,
    only the reason; the demo's lines say the fit is not meaningful."""
    above = synthetic_table(dim=2, phis=PHI_TRUE + OFFSETS, phi_j=PHI_TRUE, noise=0.03, seed=3)
    result = analyze_table(above, tmp_path, n_bootstrap=0, figures=False, joint=False)
    s_fit = result["collapse"]["2"]["S"]
    assert s_fit["params"]["phi_J"] is None
    assert "outside the data's phi range" in s_fit["undetermined"]["phi_J"]
    saved = json.loads((tmp_path / "fits.json").read_text())
    assert saved["collapse"]["2"]["S"]["params"]["phi_J"] is None
    table = pd.read_csv(tmp_path / "fits.csv")
    row = table[(table["analysis"] == "collapse_S") & (table["parameter"] == "phi_J")].iloc[0]
    assert math.isnan(row["value"]) and math.isnan(row["error"])
    assert row["note"].startswith("not determined (the fit would put it at")
    summary = (tmp_path / "summary.txt").read_text()
    assert summary == _summary_text(result)
    lines = summary.splitlines()
    s_block = lines[next(i for i, line in enumerate(lines) if "collapse S:" in line):]
    phi_line = next(line for line in s_block if line.strip().startswith("phi_J"))
    assert "not determined (the fit would put it at" in phi_line and "+-" not in phi_line
    assert "not a meaningful fit: the data do not determine phi_J" in summary
    demo = "\n".join(_fit_lines("joint", s_fit, exponents(1.0)))
    assert "not a meaningful fit" in demo and "phi_J = not determined (" in demo


# --- the model fits -----------------------------------------------------------------------------

def bagnold_table(law, phis, rates=(1e-6, 1e-5, 1e-4), noise=0.03, seed=0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = [{"dim": 2, "phi": phi, "rate": rate, "S": rate**2 * law(phi)
             * math.exp(noise * rng.standard_normal())} for phi in phis for rate in rates]
    df = pd.DataFrame(rows)
    return df.assign(S_err=noise * df["S"])


def test_well_determined_model_fits_keep_their_values():
    phis = np.linspace(0.70, 0.80, 8)
    fit = fit_viscosity(bagnold_table(lambda p: 1e-3 * (0.83 - p) ** -4.0, phis), phi_j=0.83)
    power = fit.models["power_beta4"]
    assert power.determined and all(math.isfinite(v) for v in power.params.values())
    assert power.params == power.optimum


def test_a_model_parameter_on_its_bound_is_not_determined():
    """A Bagnold coefficient that does not grow towards phi_J: the power law's phi_J is
    pushed onto the largest phi, and B and beta are measured from it."""
    phis = np.linspace(0.70, 0.80, 8)
    fit = fit_viscosity(bagnold_table(lambda p: 100.0, phis), phi_j=0.83)
    power = fit.models["power"]
    assert power.at_bound == ["phi_J"]
    assert_not_determined(power, ["phi_J", "B", "beta"], "at the bound 0.8 of its allowed range")
    assert math.isfinite(power.predict(np.array([0.75]))[0])  # the curve is still drawn
    text = "\n".join(_viscosity_lines(fit.to_dict(), 4.0))
    assert "beta = not determined (measured from phi_J" in text
    assert "phi_c = not determined (at the bound" in text


def test_a_model_error_spanning_the_whole_range_is_not_determined():
    """omega known to 3000 %: its envelope exponent could be anything in (-5, 5)."""
    rows = [{"dim": 2, "phi": phi, "rate": rate, "omega": 0.1 * (phi - 0.843) ** 0.5,
             "omega_err": 3.0 * (phi - 0.843) ** 0.5}
            for phi in (0.85, 0.86, 0.87, 0.88) for rate in (1e-6, 1e-5)]
    env = fit_omega_envelope(pd.DataFrame(rows), phi_j=0.843, max_rel_err=100)
    assert_not_determined(env.fit, ["z_phi"], "spread evenly over its whole range -5 .. 5")


def test_a_model_parameter_without_an_error_is_not_determined():
    """|phi_J - phi| = 1 at every point: beta changes nothing, so the covariance is singular."""
    phi = np.full(4, 0.5)
    fit = _fit_model("power", phi, np.array([1.0, 1.1, 0.9, 1.0]), np.full(4, 0.03),
                     {"B": 1.0, "beta": 4.0, "phi_J": 1.5}, {"phi_J": 1.5},
                     {"beta": (0.0, 50.0)}, {})
    assert_not_determined(fit, ["beta"], "its error cannot be computed")


def test_the_fit_window_figure_leaves_out_what_is_not_determined(tmp_path):
    """A window study whose every fit is undetermined (NaN values) still draws: a log axis
    without a single value used to stop the report."""
    from shearjam.analysis.report import window_figure

    names = ("phi_J", "alpha", "x_phi", "y_phi")
    rows = [{"window": "rate_max", "limit": limit, "quantity": q, "fit_failed": False,
             "at_overlap_limit": False, "skipped": "", "undetermined": "phi_J: outside",
             **{n: math.nan for n in names}, **{f"{n}_err": math.nan for n in names}}
            for limit in (1e-5, 1e-4) for q in ("T", "S")]
    window_figure(pd.DataFrame(rows), "rate_max", 2, 1.0).savefig(tmp_path / "w.png")
    assert (tmp_path / "w.png").stat().st_size > 1000
