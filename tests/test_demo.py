"""The main job in its reduced form: sweep, collapse fits, figures and the text summary."""

from __future__ import annotations

import json

import matplotlib.image as mpimg

from shearjam.cli import main
from shearjam.demo import demo_campaign


def test_demo_quick_end_to_end(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path), "--workers", "2",
                 "--bootstrap", "5"]) == 0
    text = capsys.readouterr().out
    assert "joint T, S, omega collapse fit, all rates:" in text and "phi_J = " in text
    assert "theory" in text
    # the quick grid has no rate in the paper's window, and the summary says so
    assert "paper's window only (0 points): no points at rates <= 5e-05" in text
    analysis = tmp_path / "analysis"
    fits = json.loads((analysis / "fits.json").read_text())
    assert fits["n_rows"] == len(demo_campaign(quick=True))
    for name in ("collapse_T", "collapse_S", "collapse_omega"):
        image = mpimg.imread(analysis / f"{name}.png")
        assert image.std() > 0.01  # not blank
        assert (analysis / f"{name}.pdf").stat().st_size > 1000
    # a rerun finds every point in the store and runs nothing
    assert main(["demo", "--quick", "--out", str(tmp_path), "--bootstrap", "5"]) == 0
    assert "0 run now" in capsys.readouterr().out


def test_demo_campaign_is_the_documented_grid():
    campaign = demo_campaign()
    phis = sorted({c.phi for c in campaign.points()})
    rates = sorted({c.rate for c in campaign.points()})
    assert min(phis) < 0.84285 < max(phis)  # both sides of phi_J
    assert rates[-1] / rates[0] >= 100  # at least two decades
    assert {c.n for c in campaign.points()} == {512} and {c.dim for c in campaign.points()} == {2}


def test_demo_fits_its_time_budget_on_two_cores():
    # issue 37: the first command (install and compilation, about 1.5 min, included) within
    # 8 minutes on 2 cores; the sweep's estimate at the engine's default speed leaves that room
    from shearjam.campaign.sweep import point_cost_s

    costs = [point_cost_s(c) for c in demo_campaign().points()]
    assert sum(costs) / 2 <= 6 * 60 and max(costs) <= 3 * 60
    rates = sorted({c.rate for c in demo_campaign().points()})
    assert sum(r <= 5e-5 for r in rates) >= 2  # two rates in the paper's window


def test_demo_summary_says_which_regime_its_rates_are_in():
    from shearjam.demo import regime_text

    fast = "\n".join(regime_text([3e-5, 1e-4, 3e-4, 1e-3, 3e-3]))
    assert "80% of the points lie above" in fast and "Hatano" in fast
    slow = "\n".join(regime_text([5e-7, 5e-6, 5e-5]))
    assert "Hatano" not in slow and "5e-07 .. 5e-05" in slow


def test_demo_fit_lines_say_when_the_overlap_limit_sets_the_fit():
    from shearjam.analysis.theory import exponents
    from shearjam.demo import _fit_lines

    fit = {"params": {"phi_J": 0.841, "alpha": 2.9, "x_phi": 4.2}, "errors": {},
           "quality": 0.9, "quality_theory": 3.4, "at_overlap_limit": True}
    assert "the limit, not the data" in "\n".join(_fit_lines("fit", fit, exponents(1.0)))
    fit["at_overlap_limit"] = False
    assert "overlap limit" not in "\n".join(_fit_lines("fit", fit, exponents(1.0)))


def test_window_fit_needs_three_rates_over_a_decade():
    import numpy as np

    from shearjam.analysis.theory import synthetic_table
    from shearjam.demo import paper_window_fit

    phis = 0.84285 + np.array([-0.02, -0.01, -0.005, 0.005, 0.01, 0.02])
    narrow = synthetic_table(dim=2, phis=phis, rates=np.array([1e-5, 3e-5, 1e-4]), seed=4)
    fit = paper_window_fit(narrow, n_bootstrap=2)
    assert "params" not in fit and fit["rows"] == 12
    assert "2 rates (1e-05, 3e-05) span a factor 3" in fit["skipped"]
    wide = synthetic_table(dim=2, phis=phis, rates=np.array([1e-6, 5e-6, 3e-5]), seed=4)
    assert "params" in paper_window_fit(wide, n_bootstrap=2)
