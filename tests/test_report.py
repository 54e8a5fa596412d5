"""The validation report: its analyses recover known inputs, and it rebuilds from the
committed tables."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.report import (
    DataSet,
    _lowest_rate_amplitude,
    amplitudes_at_phi_j,
    build_report,
    collapse_by_size,
    finite_size_table,
    fit_bagnold_corrected,
    fit_window_study,
    linked_figures,
    load_results,
    rate_exponents_at_phi_j,
    rate_exponents_by_size,
    reference_n,
    seed_scatter_table,
    split_datasets,
    stationarity_table,
)
from shearjam.analysis.theory import (
    PAPER_AMPLITUDES,
    PHI_J,
    Exponents,
    exponents,
    synthetic_table,
)
from shearjam.cli import main
from shearjam.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def synthetic_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder with one table made from the paper's scaling forms (2 % noise)."""
    folder = tmp_path_factory.mktemp("results")
    table = synthetic_table(dim=2, noise=0.02, seed=3).assign(version="synthetic")
    table.to_csv(folder / "synthetic-2d.csv", index=False)
    return folder


def test_fit_window_recovers_the_input_exponents(synthetic_results: Path) -> None:
    df = load_results(synthetic_results)
    study = fit_window_study(df, 2, n_bootstrap=8, seed=1)
    exps = exponents(1.0)
    assert set(study["window"]) == {"rate_max", "phi_max", "phi_min"}
    assert (study["fit_failed"] == (study["quality"] > study["quality_theory"])).all()
    assert (study["skipped"] == "").all()
    assert not study["at_overlap_limit"].any()
    assert (study["n_overlap"] > study["n_points"] // 3).all()
    for _, row in study.iterrows():
        phi_name = "x_phi" if row["quantity"] == "T" else "y_phi"
        target = exps.x_phi if row["quantity"] == "T" else exps.y_phi
        # the crossover function of synthetic data is not the true one only in shape, so the
        # fit must find the input exponents and phi_J, within errors plus a small bias
        assert abs(row[phi_name] - target) < 4 * row[f"{phi_name}_err"] + 0.1, row.to_dict()
        assert abs(row["alpha"] - exps.alpha) < 4 * row["alpha_err"] + 0.1, row.to_dict()
        assert abs(row["phi_J"] - PHI_J[2]) < 4 * row["phi_J_err"] + 5e-4, row.to_dict()


def test_window_figure_leaves_out_failed_fits() -> None:
    """A fit that collapses its rows worse than the theory's values did not find its optimum,
    one at the overlap limit is set by that limit, and a skipped window has no fit: the figure
    of the fit-window study draws none of them."""
    from shearjam.analysis.report import _fit_failed, window_figure

    study = pd.DataFrame({
        "window": "rate_max", "limit": [1e-6, 2e-6, 5e-6, 1e-5, 2e-5], "quantity": "T",
        "quality": [np.nan, 10.9, 0.8, 0.9, 1.0], "quality_theory": [4.1, 3.9, 3.4, 5.0, 7.7],
        "phi_J": [np.nan, 0.8414, 0.8414, 0.8414, 0.8414], "phi_J_err": 1e-4, "alpha": 2.1,
        "alpha_err": 0.05, "x_phi": [np.nan, 2.98, 2.65, 4.2, 2.61], "x_phi_err": 0.1,
        "skipped": ["too little overlap", "", "", "", ""],
        "at_overlap_limit": [False, False, False, True, False]})
    assert [_fit_failed(r) for _, r in study.iloc[1:].iterrows()] == [True, False, False, False]
    study["fit_failed"] = [False] + [_fit_failed(r) for _, r in study.iloc[1:].iterrows()]
    fig = window_figure(study, "rate_max", 2, 1.0)
    drawn = fig.axes[2].lines[0].get_xdata()  # x_phi panel, the fit of T
    assert list(drawn) == [5e-6, 2e-5]


def test_window_figure_gives_each_quantity_one_colour() -> None:
    """The y_phi panel has only the S fit; it must be drawn in the colour of the S fits of
    phi_J and alpha, not in the first colour, which the other panels give to T."""
    from matplotlib.colors import to_hex

    from shearjam.analysis.report import window_figure

    limits = [5e-6, 1e-5, 2e-5]
    study = pd.DataFrame([
        {"window": "rate_max", "limit": lim, "quantity": q, "phi_J": 0.8414,
         "phi_J_err": 1e-4, "alpha": 2.1, "alpha_err": 0.05, "x_phi": 2.8, "x_phi_err": 0.1,
         "y_phi": 1.2, "y_phi_err": 0.05, "skipped": "", "at_overlap_limit": False,
         "fit_failed": False}
        for q in ("T", "S") for lim in limits])
    fig = window_figure(study, "rate_max", 2, 1.0)

    def colours(ax: object) -> dict[str, str]:
        return {line.get_label(): to_hex(line.get_color()) for line in ax.lines
                if line.get_label().startswith("fit of")}

    phi_j, alpha, x_phi, y_phi = (colours(ax) for ax in fig.axes[:4])
    assert phi_j == alpha and phi_j["fit of T"] != phi_j["fit of S"]
    assert x_phi == {"fit of T": phi_j["fit of T"]}
    assert y_phi == {"fit of S": phi_j["fit of S"]}


def test_fit_window_keeps_a_window_whose_curves_do_not_overlap(synthetic_results: Path
                                                               ) -> None:
    """The lowest rate window of a grid whose rates are far apart has one rate per phi: no
    collapse can be fitted there. Its row stays, with the reason and no parameters."""
    df = load_results(synthetic_results)
    low = df[df["rate"] <= sorted(df["rate"].unique())[1] * 1.001]  # the two lowest rates
    study = fit_window_study(low, 2, n_bootstrap=0, min_rates=1)
    lowest = study[(study["window"] == "rate_max") & (study["limit"] == low["rate"].min())]
    assert len(lowest) == 2 and (lowest["skipped"] != "").all()
    assert lowest["phi_J"].isna().all() and not lowest["fit_failed"].any()


def test_rate_exponents_at_phi_j_recover_the_critical_branch() -> None:
    """At phi = phi_J the scaling forms are pure powers of the rate, X ~ rate^x_gamma etc."""
    exps = exponents(1.0)
    rng = np.random.default_rng(5)
    rates = np.geomspace(5e-7, 5e-5, 6)
    rows = {"dim": 2, "n": 1000, "phi": PHI_J[2], "rate": rates, "delta": 1.0,
            "campaign": "synthetic", "version": "synthetic"}
    for q, (_, b) in (("T", exps.of("T")), ("S", exps.of("S")), ("omega", exps.of("omega"))):
        rows[q] = 0.03 * rates**b * np.exp(0.01 * rng.standard_normal(len(rates)))
        rows[f"{q}_err"] = 0.01 * rows[q]
    (ds,) = split_datasets(pd.DataFrame(rows))
    fitted = {r["quantity"]: r for r in rate_exponents_at_phi_j(ds)}
    for q in ("T", "S", "omega"):
        assert abs(fitted[q]["exponent"] - exps.of(q)[1]) < 4 * fitted[q]["err"]
        assert fitted[q]["err"] < 0.02


def test_rate_exponents_by_size_fit_each_size_on_its_own(tmp_path: Path) -> None:
    """S ~ rate^0.4 at N = 1000 and rate^0.5 at N = 4000: each size gets its own slope, and
    the finite-size section tabulates both; a size with two rates is left out."""
    from shearjam.analysis.report import _finite_size_section

    rates = np.geomspace(1e-6, 5e-5, 5)
    parts = []
    for n, b in ((1000, 0.4), (4000, 0.5)):
        part = {"dim": 2, "n": n, "phi": PHI_J[2], "rate": rates, "delta": 1.0,
                "campaign": "synthetic", "version": "synthetic", "seed": 0}
        for q, slope in (("T", 1.2), ("S", b), ("omega", 0.2)):
            part[q] = 0.03 * rates**slope
            part[f"{q}_err"] = 0.01 * part[q]
        parts.append(pd.DataFrame(part))
    parts.append(parts[1].iloc[:2].assign(n=16000))
    (ds,) = split_datasets(pd.concat(parts, ignore_index=True))
    by_size = rate_exponents_by_size(ds)
    assert sorted(by_size) == [1000, 4000]
    slopes = {n: {f["quantity"]: f["exponent"] for f in fits} for n, fits in by_size.items()}
    assert slopes[1000]["S"] == pytest.approx(0.4) and slopes[4000]["S"] == pytest.approx(0.5)
    assert slopes[4000]["T"] == pytest.approx(1.2)
    numbers: dict = {}
    lines = _finite_size_section(ds, finite_size_table(ds.rows, 1000), tmp_path, numbers, [],
                                 by_size, n_bootstrap=0, seed=0)
    page = "\n".join(lines)
    assert "| S | 0.4 ± " in page and "| N = 4000 (5 rates) |" in page
    assert set(numbers["rate_exponents_by_size"]) == {"1000", "4000"}


def test_finite_size_against_phi_has_its_own_figure(tmp_path: Path) -> None:
    """N = 4000 at five phi at 1e-5 and at one of them also at 1e-4: the ratios against Phi
    get their own figure (the rate with five phi), the ratios against the rate keep only the
    phi with two rates; with three phi at 1e-5 there is no figure against Phi."""
    from shearjam.analysis.report import (
        _finite_size_section,
        _rates_across_phi,
        finite_size_figure,
        finite_size_phi_figure,
    )

    phis = PHI_J[2] + np.array([-0.01, -0.005, 0.0, 0.005, 0.01])
    ref = pd.DataFrame({"n": 1000, "phi": [*phis, phis[2]], "rate": [1e-5] * 5 + [1e-4]})
    big = ref.assign(n=4000)
    rows = pd.concat([ref, big], ignore_index=True).assign(
        dim=2, delta=1.0, seed=0, campaign="synthetic", version="synthetic")
    rows["S"] = np.where(rows["n"] == 4000, 0.9, 1.0) * rows["rate"] ** 0.4
    rows["S_err"] = 0.02 * rows["S"]
    table = finite_size_table(rows, 1000)
    assert _rates_across_phi(table) == [(4000, 1e-5)]
    assert finite_size_phi_figure(table[table["phi"].isin(phis[:3])], PHI_J[2]) is None
    labels = finite_size_figure(table, PHI_J[2]).axes[0].get_legend_handles_labels()[1]
    assert labels == ["$N$ = 4000, $\\Phi$ = +0.0000"]
    (ds,) = split_datasets(rows)
    files: list[Path] = []
    page = "\n".join(_finite_size_section(ds, table, tmp_path, {}, files, {}, 0, 0))
    assert "figures/inertial-delta1-D2-paper-finite-size-phi.png" in page
    assert {f.name for f in files} == {"inertial-delta1-D2-paper-finite-size.png",
                                       "inertial-delta1-D2-paper-finite-size-phi.png"}
    assert all(f.stat().st_size > 1000 for f in files)


def test_corrected_bagnold_fit_recovers_beta_and_correction() -> None:
    phi_j, beta, c = 0.84285, 4.6, -8.0
    absphi = np.array([0.002, 0.004, 0.008, 0.015, 0.025, 0.04])
    value = 3e-3 * absphi**-beta * (1 + c * absphi)
    pts = pd.DataFrame({"phi": phi_j - absphi, "value": value, "err": 1e-3 * value})
    fit = fit_bagnold_corrected(pts, phi_j)
    assert fit.params["beta"] == pytest.approx(beta, abs=1e-3)
    assert fit.params["c"] == pytest.approx(c, rel=1e-3)
    assert fit.chi2 < 1e-6


def test_bagnold_fit_with_phi_j_fixed_and_local_exponents() -> None:
    """A pure power law B |Phi|^-3.3 (1 % errors): the fit with phi_J fixed gets beta and B
    back exactly and every local exponent is 3.3; with a correction term the local exponent
    moves with |Phi| as d ln(1 + c|Phi|)/d ln|Phi| says."""
    from shearjam.analysis.report import fit_bagnold_fixed_phi_j, local_bagnold_exponents

    phi_j = 0.84285
    absphi = np.array([0.0075, 0.01, 0.015, 0.02, 0.03])
    value = 2e-3 * absphi**-3.3
    pts = pd.DataFrame({"phi": phi_j - absphi, "value": value, "err": 0.01 * value})
    fit = fit_bagnold_fixed_phi_j(pts, phi_j)
    assert fit.params["beta"] == pytest.approx(3.3, abs=1e-6)
    assert fit.params["B"] == pytest.approx(2e-3, rel=1e-5)
    assert fit.params["phi_J"] == phi_j and fit.dof == 3
    local = local_bagnold_exponents(pts, phi_j)
    assert list(local["abs_phi_lo"]) == pytest.approx(absphi[:-1])
    assert list(local["beta"]) == pytest.approx([3.3] * 4)
    assert list(local["err"]) == pytest.approx(np.sqrt(2) * 0.01 / np.log(absphi[1:] / absphi[:-1]))
    c = -10.0
    corrected = pts.assign(value=value * (1 + c * absphi))
    got = local_bagnold_exponents(corrected, phi_j)["beta"].to_numpy()
    expect = 3.3 - np.log((1 + c * absphi[1:]) / (1 + c * absphi[:-1])) / np.log(
        absphi[1:] / absphi[:-1])
    assert got == pytest.approx(expect)
    assert np.all(np.diff(got) > 0)  # c < 0: the effective beta falls towards phi_J
    with pytest.raises(ConfigError, match=">= 3 points"):
        fit_bagnold_fixed_phi_j(pts.iloc[:2], phi_j)


def test_bagnold_distance_window_sees_where_the_power_law_ends() -> None:
    """B |Phi|^-4.5 up to |Phi| = 0.02 that turns into |Phi|^-2.5 beyond (continuous there):
    the windows that hold only near points give 4.5 exactly, each far point that joins pulls
    beta down and the chi2 up, and the glance table's near value is the |Phi| <= 0.02 fit."""
    from shearjam.analysis.report import _near_beta, bagnold_distance_window

    phi_j = 0.64455
    absphi = np.array([0.005, 0.0075, 0.01, 0.02, 0.03, 0.04])
    value = np.where(absphi <= 0.02, absphi**-4.5, 0.02**-2.0 * absphi**-2.5)
    pts = pd.DataFrame({"phi": phi_j - absphi, "value": value, "err": 0.02 * value})
    window = bagnold_distance_window(pts, phi_j)
    assert list(window["n"]) == [3, 4, 5, 6]
    assert list(window["abs_phi_max"]) == pytest.approx([0.01, 0.02, 0.03, 0.04])
    assert list(window["beta"][:2]) == pytest.approx([4.5, 4.5], abs=1e-6)
    assert list(window["chi2_dof"][:2]) == pytest.approx([0.0, 0.0], abs=1e-8)
    assert window["beta"].iloc[2] < 4.4 and window["beta"].iloc[3] < window["beta"].iloc[2]
    assert window["chi2_dof"].iloc[3] > 10
    near = _near_beta({"distance_window": window.to_dict(orient="list")})
    assert near.startswith("4.5") and near.endswith("4 φ")
    assert bagnold_distance_window(pts.iloc[:2], phi_j).empty
    assert _near_beta({"distance_window": window[window["n"] > 4].to_dict(orient="list")}) == "–"
    assert _near_beta({}) == "–"
    empty = bagnold_distance_window(pts.iloc[:2], phi_j).to_dict(orient="list")
    assert _near_beta({"distance_window": empty}) == "–"


def test_corrected_bagnold_fit_needs_four_points() -> None:
    pts = pd.DataFrame({"phi": [0.80, 0.82, 0.83], "value": [1.0, 2.0, 4.0],
                        "err": [0.1, 0.1, 0.1]})
    with pytest.raises(ConfigError, match=">= 4 points"):
        fit_bagnold_corrected(pts, 0.84285)


def test_report_page_from_synthetic_tables(synthetic_results: Path, tmp_path: Path) -> None:
    stale = tmp_path / "out" / "figures" / "inertial-delta1-D3-paper-viscosity-a.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"an earlier build's figure")
    report = build_report(synthetic_results, tmp_path / "out", n_bootstrap=4)
    assert not stale.exists()  # this build made no such figure
    page = (tmp_path / "out" / "report.md").read_text()
    for heading in ("## D = 2, Δ = 1, inertial", "### Fig. 1", "### Fit-window study",
                    "### Fig. 2", "### Amplitudes at φ_J", "## Not yet in the tables"):
        assert heading in page
    # every figure the page shows exists, and each is a link to its full-size file
    images = re.findall(r"(\[?)!\[[^\]]*\]\(([^)]+)\)(?:\{[^}]*\})?(\]\(([^)]+)\))?", page)
    assert len(images) > 10
    for opening, ref, _, target in images:
        assert (tmp_path / "out" / ref).is_file(), ref
        assert opening == "[" and target == ref, ref
    # every row of every table has its header's number of cells (a bare | in a cell, as in
    # |Phi|, would split it)
    block: list[int] = []
    for line in [*page.splitlines(), ""]:
        if line.startswith("|"):
            block.append(len(re.split(r"(?<!\\)\|", line.strip())) - 2)
        elif block:
            assert len(set(block)) == 1, block
            block = []
    assert report.numbers["datasets"]["inertial-delta1-D2-paper"]["collapse"]
    # the synthetic data follow the theory, so its values collapse them (Fig. 1)
    entries = report.numbers["datasets"]["inertial-delta1-D2-paper"]["collapse"]
    qualities = [e["quality_theory"] for e in entries if e["window"] == "paper window"]
    assert all(q < 3 for q in qualities), qualities
    # the summary at the top repeats the sections' numbers, before the first section
    glance = page[page.index("## At a glance"):page.index("## D = 2, Δ = 1, inertial")]
    s_fit = next(e for e in entries if e["window"] == "paper window" and e["quantity"] == "S")
    s_row = next(line for line in glance.splitlines() if line.startswith("| D = 2, Δ = 1, N =")
                 and "| S |" in line)
    assert f"{s_fit['fit']['y_phi']:.3g} ± {s_fit['errors']['y_phi']:.2g} (1;" in s_row
    (bagnold_row,) = [line for line in glance.splitlines() if line.startswith("| D = 2, Δ = 1 |")]
    beta = float(bagnold_row.split("|")[3].split("±")[0])
    assert beta == pytest.approx(4.0, abs=0.2)  # the synthetic Bagnold branch has beta = 4


def test_finite_size_table_pairs_points_and_averages_seeds() -> None:
    """Two seeds at N = 4000 against one run at N = 1000: the seed mean 1.3 with error
    sqrt(0.1^2 + 0.1^2) / 2, so z = 0.3 / sqrt(0.1^2 + 0.005) exactly; a point without a
    partner at the reference size is left out."""
    rows = pd.DataFrame({
        "n": [1000, 1000, 1000, 4000, 4000, 4000],
        "phi": [0.84, 0.84, 0.85, 0.84, 0.84, 0.86],
        "rate": [1e-4, 1e-5, 1e-4, 1e-4, 1e-4, 1e-4],
        "seed": [0, 0, 0, 0, 1, 0],
        "S": [1.0, 2.0, 3.0, 1.2, 1.4, 9.0],
        "S_err": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
    })
    assert reference_n(rows) == 1000
    table = finite_size_table(rows)
    assert len(table) == 1
    r = table.iloc[0]
    assert (r["n"], r["n_ref"], r["seeds"], r["seeds_ref"]) == (4000, 1000, 2, 1)
    assert r["S"] == pytest.approx(1.3)
    assert r["S_err"] == pytest.approx(np.sqrt(0.02) / 2)
    assert r["S_ratio"] == pytest.approx(1.3)
    assert r["S_z"] == pytest.approx(0.3 / np.sqrt(0.01 + 0.005))
    assert "T_ratio" not in table  # only the quantities the rows have
    assert "P_ratio" not in finite_size_table(rows.assign(P=np.nan, P_err=np.nan))
    # a tie of row counts picks the smaller size as the reference
    assert reference_n(rows.iloc[[0, 3]]) == 1000


def test_seed_scatter_against_the_blocking_errors() -> None:
    """Three seeds at 1, 2, 3: about their mean 2, chi2/dof = (1 + 0 + 1) / 2 / err^2."""
    rows = pd.DataFrame({"n": 1000, "phi": [0.84] * 3 + [0.85] * 3 + [0.86],
                         "rate": 1e-4, "seed": [0, 1, 2] * 2 + [0],
                         "S": [1.0, 2.0, 3.0] * 2 + [5.0],
                         "S_err": [1.0] * 3 + [0.1] * 3 + [1.0]})
    table = seed_scatter_table(rows).set_index("phi")
    assert list(table.index) == [0.84, 0.85]  # one seed at 0.86: nothing to compare
    assert table.loc[0.84, "S_chi2_dof"] == pytest.approx(1.0)
    assert table.loc[0.85, "S_chi2_dof"] == pytest.approx(100.0)
    assert table.loc[0.84, "S_scatter_ratio"] == pytest.approx(1.0)
    assert table.loc[0.85, "S_scatter_ratio"] == pytest.approx(10.0)
    assert (table["seeds"] == 3).all() and "T_chi2_dof" not in table


def test_stationarity_counts_the_drifting_rows() -> None:
    """rms of the halves z, the rows beyond 3 and the normal expectation of that count."""
    z = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, 5.0, np.nan])
    rows = pd.DataFrame({"S_halves_z": z, "T_halves_z": 0.5 * z})
    table = stationarity_table(rows).set_index("quantity")
    assert list(table.index) == ["T", "S"]  # P and Z not in the rows: left out
    assert table.loc["S", "rows"] == 8
    assert table.loc["S", "rms_z"] == pytest.approx(np.sqrt((7 + 25) / 8))
    assert table.loc["S", "drifting"] == 1 and table.loc["T", "drifting"] == 0
    assert table.loc["S", "expected"] == pytest.approx(8 * 0.0026998, rel=1e-3)
    assert stationarity_table(rows.drop(columns=["S_halves_z", "T_halves_z"])).empty


def test_report_fits_one_size_and_compares_the_others(synthetic_results: Path,
                                                      tmp_path: Path) -> None:
    base = load_results(synthetic_results).drop(columns="campaign")
    near = base[np.isclose(base["phi"], PHI_J[2] + 0.002) & (base["rate"] > 1e-5)]
    # the same points at four times the size, S 30 % higher (a finite-size effect)
    big = near.assign(n=4 * near["n"], S=1.3 * near["S"], S_err=1.3 * near["S_err"])
    # the halves test of each window: one row of the larger size drifts
    big = big.assign(S_halves_z=[6.0] + [0.5] * (len(big) - 1))
    folder = tmp_path / "results"
    folder.mkdir()
    base.to_csv(folder / "small.csv", index=False)
    big.to_csv(folder / "big.csv", index=False)
    # a second packing of three points, 2 % off: the seed check compares them
    again = base.iloc[:3].assign(seed=1, S=1.02 * base["S"].iloc[:3])
    again.to_csv(folder / "again.csv", index=False)
    # the larger size also at phi_J itself, at three rates of the window: S ~ rate^0.5
    rates = np.array([1e-6, 5e-6, 2e-5])
    crit = pd.DataFrame({"dim": 2, "n": int(big["n"].iloc[0]), "phi": PHI_J[2], "rate": rates,
                         "delta": 1.0, "seed": 0, "version": "synthetic",
                         "T": rates**1.2, "S": rates**0.5, "omega": rates**0.2})
    for q in ("T", "S", "omega"):
        crit[f"{q}_err"] = 0.01 * crit[q]
    crit.to_csv(folder / "crit.csv", index=False)
    report = build_report(folder, tmp_path / "out", n_bootstrap=4)
    page = report.page
    n_ref, n_big = int(base["n"].iloc[0]), int(big["n"].iloc[0])
    assert f"- At φ_J, N = {n_big} (3 rates; finite-size section): T: 1.2 ± " in page
    assert "S: 0.5 ± " in page.split(f"- At φ_J, N = {n_big}")[1].splitlines()[0]
    assert f"### Finite size: N = {n_big} against N = {n_ref}" in page
    assert "### Seeds: the blocking errors against independent packings" in page
    assert len(report.numbers["datasets"]["inertial-delta1-D2-paper"]["seeds"]) == 3
    entry = report.numbers["datasets"]["inertial-delta1-D2-paper"]
    assert len(entry["finite_size"]) == len(big)  # none at phi_J at the reference size
    for r in entry["finite_size"]:
        assert r["S_ratio"] == pytest.approx(1.3)
        assert r["T_ratio"] == pytest.approx(1.0)
    assert "S differs by up to" in page and "T, omega agree" in page
    # the stationarity summary counts every size's rows that have the test
    (stationarity,) = entry["stationarity"]
    assert stationarity["rows"] == len(big) and stationarity["drifting"] == 1
    assert f"N = {n_big}, Φ = +0.0020" in page.split("### Stationarity")[1]
    # the collapse fits saw the reference size only
    assert all(e["rows"] <= len(base) + len(again) for e in entry["collapse"])
    assert f"N = {n_ref};" in entry["provenance"] or f"N = {n_ref}," in entry["provenance"]
    # the larger size's amplitude at phi_J is X / rate^p with the theory's p: 1 at every
    # rate for T and omega (their p is the rows'), rate^0.1 for S (p = 0.4); in units of
    # the paper's A c^p, per size in its own section and in the At-a-glance table
    exps, amp = exponents(1.0), PAPER_AMPLITUDES[2]
    big_amps = entry["amplitudes_by_size"][str(n_big)]
    assert {a["rate"] for a in big_amps} == set(rates)
    for a in big_amps:
        c, a_paper = amp.of(a["quantity"])
        value = a["rate"] ** 0.1 if a["quantity"] == "S" else 1.0
        assert a["ratio"] == pytest.approx(value / (a_paper * c ** exps.of(a["quantity"])[1]))
    c, a_paper = amp.of("S")
    want = f"{1e-6 ** 0.1 / (a_paper * c ** 0.4):.2g}"
    assert "The amplitudes at φ_J (X/γ̇^p" in page.split("### Finite size")[1]
    glance_s = next(line for line in page.split("## At a glance")[1].splitlines()
                    if line.startswith("| D = 2, Δ = 1, N = ") and "| S |" in line)
    assert f"{want} ± " in glance_s and f"at 1e-06, N = {n_big}" in glance_s


def test_amplitudes_at_phi_j_are_the_papers_for_its_critical_branch() -> None:
    """Rows at phi_J with X = A (c rate)^p exactly, the paper's critical branch with its
    amplitude A and time scale c (t_D, s_D, w_D), give the ratio 1 at every rate; a second
    seed with twice the stress gives 2, and the At-a-glance entry is the weighted mean of the
    two seeds at the lowest rate. Rows off phi_J or outside the paper's window are left out."""
    exps, amp = exponents(1.0), PAPER_AMPLITUDES[2]
    rows = []
    for rate, seed, factor in ((1e-6, 0, 1.0), (1e-6, 1, 2.0), (1e-5, 0, 1.0), (5e-5, 0, 1.0),
                               (1e-3, 0, 1.0)):
        row = {"dim": 2, "n": 1000, "phi": PHI_J[2], "rate": rate, "seed": seed}
        for q in ("T", "S", "omega"):
            c, a = amp.of(q)
            value = a * (c * rate) ** exps.of(q)[1] * (factor if q == "S" else 1.0)
            row |= {q: value, f"{q}_err": 0.05 * value}
        rows.append(row)
    off = {**rows[0], "phi": PHI_J[2] - 0.01}
    ds = DataSet("inertial", 1.0, "[0.7, 0.8, 0.9, 1.0]", 2, pd.DataFrame([*rows, off]))
    amps = amplitudes_at_phi_j(ds)
    assert [(a["quantity"], a["rate"], a["seed"]) for a in amps] == [
        (q, r, s) for q in ("T", "S", "omega") for r, s in ((1e-6, 0), (1e-6, 1), (1e-5, 0),
                                                            (5e-5, 0))]
    ratios = {(a["quantity"], a["seed"]): [] for a in amps}
    for a in amps:
        ratios[a["quantity"], a["seed"]].append(a["ratio"])
    for (q, seed), values in ratios.items():
        want = 2.0 if (q, seed) == ("S", 1) else 1.0
        assert values == pytest.approx([want] * len(values), rel=1e-12)
    # weights (1 / 0.05)^2 and (1 / 0.1)^2 on the ratios 1 and 2: (400 + 200) / 500
    assert _lowest_rate_amplitude(amps, "S").startswith("1.2 ±")
    assert _lowest_rate_amplitude(amps, "T").startswith("1 ±")
    assert _lowest_rate_amplitude(amps, "S").endswith("at 1e-06")


def test_hertz_data_are_compared_with_the_general_delta_theory(tmp_path: Path) -> None:
    """Delta = 3/2: the theory's exponents for that Delta, no Hatano (linear springs) and no
    paper amplitudes (given for Delta = 1 only)."""
    folder = tmp_path / "results"
    folder.mkdir()
    synthetic_table(dim=2, delta=1.5, noise=0.02, seed=2).assign(version="s").to_csv(
        folder / "hertz.csv", index=False)
    page = build_report(folder, tmp_path / "out", n_bootstrap=3).page
    section = page.split("## D = 2, Δ = 1.5, inertial (")[1]
    exps = exponents(1.5)
    assert f"x_Φ = {exps.x_phi:.3g}" in section and "Hatano" not in section
    assert "The paper gives amplitudes for Δ = 1 only" in section




def test_overdamped_collapse_recovers_phi_j_and_beta() -> None:
    """Synthetic Olsson-Teitel data from the overdamped scaling forms (beta = 2.7, phi_J =
    0.8434, both sides of it): the collapse fits find them, with y_phi fixed at Delta and
    free."""
    from shearjam.analysis.report import DataSet, overdamped_collapse

    exps = exponents(1.0, dynamics="overdamped", beta=2.7)
    phis = 0.8434 + np.array([-0.03, -0.02, -0.012, -0.006, -0.003, 0.003, 0.006, 0.012, 0.02])
    table = synthetic_table(dim=2, phis=phis, rates=np.geomspace(3e-7, 1e-4, 6), exps=exps,
                            phi_j=0.8434, noise=0.01, seed=4, dynamics="overdamped")
    ds = DataSet("overdamped", 1.0, "[1.0, 1.4]", 2, table.assign(campaign="synthetic"))
    fits = {c["fit"]: c for c in overdamped_collapse(ds, n_bootstrap=4, seed=0)}
    for c in fits.values():
        assert c["phi_J"] == pytest.approx(0.8434, abs=1e-3), c
        assert c["beta"] == pytest.approx(2.7, abs=0.15), c
        assert c["jammed_phis"] == 4
    assert fits["y_Φ = Δ"]["y_phi"] == 1.0

def test_rate_ramps_get_their_flow_curve_and_hysteresis_test(tmp_path: Path) -> None:
    folder, ramps = tmp_path / "results", tmp_path / "ramps"
    folder.mkdir()
    ramps.mkdir()
    synthetic_table(dim=2, delta=1.5, noise=0.02, seed=2).assign(version="s").to_csv(
        folder / "hertz.csv", index=False)
    config = json.dumps({"dim": 2, "n": 1000, "phi": 0.8, "contact_law": "frictional",
                         "mu": 1.0, "seed": 0})
    rates = [1e-3, 1e-4, 1e-5, 1e-4, 1e-3]
    stress = [2e-3, 1.5e-3, 1.4e-3, 2e-5, 1e-4]  # a loop: the up branch far below the down
    pd.DataFrame({"stage": range(5), "branch": ["start", "down", "down", "up", "up"],
                  "rate": rates, "S": stress, "S_err": [1e-5] * 5, "T": [1e-6] * 5,
                  "T_err": [1e-8] * 5, "bagnold": np.array(stress) / np.array(rates) ** 2,
                  "S_q05": [1e-6] * 5, "S_q95": [3e-3] * 5, "version": "s",
                  "config": config}).to_csv(ramps / "mu1-phi0.80.csv", index=False)
    # the same protocol from another packing: pooled with the first
    other = pd.read_csv(ramps / "mu1-phi0.80.csv")
    other["S"] = other["S"] * [1.0, 1.0, 1.0, 3.0, 1.2]
    other["config"] = config.replace('"seed": 0', '"seed": 1')
    other.to_csv(ramps / "mu1-phi0.80-s1.csv", index=False)
    # a strain trace for the first ramp only
    (ramps / "traces").mkdir()
    pd.DataFrame({"stage": [0, 0, 1], "branch": ["start", "start", "down"],
                  "rate": [1e-3, 1e-3, 1e-4], "strain": [0.5, 1.0, 1.5],
                  "stage_strain": [0.5, 1.0, 0.5], "transient": [True, False, False],
                  "records": [10, 10, 10], "S": [1e-3, 2e-3, 1e-4], "T": [1e-6] * 3,
                  "P": [1e-2] * 3, "Z": [3.0, 3.1, 2.0]}).to_csv(
        ramps / "traces" / "mu1-phi0.80.csv", index=False)
    # a hold: one stage continuing another ramp's state, in the same configuration
    hold = other.iloc[[3]].assign(stage=0, branch="start", strain0=0.25,
                                  origin="/x/mu1-phi0.80/stage-02", S_halves_z=-1.5,
                                  Z=2.5, Z_err=0.1, errors_converged=True,
                                  config=config)
    hold.to_csv(ramps / "hold.csv", index=False)
    report = build_report(folder, tmp_path / "out", n_bootstrap=3, ramps=ramps)
    section = report.page.split("## Rate ramps")[1]
    assert "continues the end state of another run (`mu1-phi0.80/stage-02`)" in section
    assert "| 0 | 0.0001 | " in section and "| -1.5 | yes |" in section
    assert "Pooled over 3" not in section  # the hold is not one more seed of the ramps
    assert (tmp_path / "out" / "figures" / "ramp-mu1-phi0.80-trace.png").is_file()
    assert "### `mu1-phi0.80`: D = 2, N = 1000, φ = 0.8, frictional, μ = 1, seed 0" in section
    assert (tmp_path / "out" / "figures" / "ramp-mu1-phi0.80.png").is_file()
    loop = report.numbers["ramps"]["mu1-phi0.80"]["hysteresis"]
    assert [row["rate"] for row in loop] == [1e-4, 1e-3]
    assert loop[0]["z"] == pytest.approx((2e-5 - 1.5e-3) / (2**0.5 * 1e-5))
    assert "| 0.0001 |" in section
    assert "### Pooled over 2 seeds: `mu1-phi0.80-s1`, `mu1-phi0.80`" in section
    pooled = report.numbers["ramps"]["mu1-phi0.80-s1+mu1-phi0.80"]["pooled"]
    at = {row["rate"]: row for row in pooled}
    # differences at 1e-4: 2e-5 - 1.5e-3 and 6e-5 - 1.5e-3
    assert at[1e-4]["diff"] == pytest.approx(0.5 * (2e-5 + 6e-5) - 1.5e-3)
    assert at[1e-4]["diff_err"] == pytest.approx(2e-5)

def test_friction_jamming_estimate_per_system_size(tmp_path: Path) -> None:
    """S = rate^n(phi) with n chosen per size: the flow exponent falls through 0.4 at
    0.80 + 0.02 * 0.6 = 0.812 for N = 500 and at 0.78 + 0.02 * 0.8 = 0.796 for N = 1000."""
    exponent = {500: {0.78: 2.0, 0.80: 1.0, 0.82: 0.0}, 1000: {0.78: 2.0, 0.80: 0.0, 0.82: 0.0}}
    rows = [{"dim": 2, "n": n, "phi": phi, "rate": rate, "S": rate**e, "S_err": 0.01 * rate**e,
             "T": 1e-6, "T_err": 1e-8, "omega": 1.0, "omega_err": 0.01, "delta": 1.0,
             "contact_law": "frictional", "friction_mu": 1.0, "version": "s"}
            for n, by_phi in exponent.items() for phi, e in by_phi.items()
            for rate in (1e-4, 1e-5)]
    folder = tmp_path / "results"
    folder.mkdir()
    pd.DataFrame(rows).to_csv(folder / "friction.csv", index=False)
    report = build_report(folder, tmp_path / "out", n_bootstrap=2)
    est = {r["n"]: r["phi_J"] for r in report.numbers["datasets"]["friction-D2"]["friction_phi_j"]}
    assert est[500] == pytest.approx(0.812)
    assert est[1000] == pytest.approx(0.796)
    # quoted with the grid's resolution, half its step of 0.02
    assert "| 1 | 1000 | 3.16e-05 | 0.796 ± 0.01 | 0.78 .. 0.82 (3 φ) |" in report.page


def test_report_rebuilds_from_the_committed_tables(tmp_path: Path) -> None:
    results = REPO / "validation" / "results"
    tables = sorted(results.glob("*.csv"))
    assert tables, "the validation results are committed"
    n_rows = sum(len(pd.read_csv(t)) for t in tables)
    assert main(["report", "--results", str(results), "--out", str(tmp_path),
                 "--bootstrap", "2"]) == 0
    page = (tmp_path / "report.md").read_text()
    assert f"from the {n_rows} rows of {len(tables)} committed result tables" in page
    sets = {ds.key: ds for ds in split_datasets(load_results(results))}
    # the paper's data set holds the frictionless inertial rows of the paper's mixture only:
    # frictional rows (any mu) and the overdamped bidisperse rows are data sets of their own
    paper = sets["inertial-delta1-D2-paper"]
    linear_2d = {t.stem: pd.read_csv(t) for t in tables if t.stem.startswith("v01-")}
    linear_2d = {k: v for k, v in linear_2d.items()
                 if set(v["delta"]) == {1.0} and set(v["dim"]) == {2}}
    assert set(paper.rows["campaign"]) == set(linear_2d)
    assert len(paper.rows) == sum(len(v) for v in linear_2d.values())
    frictional = [ds for ds in sets.values() if ds.law != "frictionless"]
    assert {ds.law for ds in frictional} >= {"mu0", "mu0.1", "mu1"}
    assert "## D = 2, frictional grains" in page


def test_report_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        build_report(tmp_path / "missing", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="no .csv tables"):
        build_report(tmp_path / "empty", tmp_path / "out")
    with pytest.raises(ConfigError, match="n_bootstrap must be >= 2"):
        build_report(tmp_path / "empty", tmp_path / "out", n_bootstrap=1)


def test_every_image_becomes_a_link_to_itself() -> None:
    page = ("![a](figures/a.png){ width=32% } ![b](figures/b.png)\n"
            "[![c](figures/c.png){ width=\"48%\" }](figures/c.png)")
    assert linked_figures(page) == (
        "[![a](figures/a.png){ width=32% }](figures/a.png) [![b](figures/b.png)](figures/b.png)"
        "\n[![c](figures/c.png){ width=\"48%\" }](figures/c.png)")


def test_provenance_names_who_recomputed_the_errors() -> None:
    rows = pd.DataFrame({"campaign": ["a", "b"], "n": [1000, 1000], "rate": [1e-4, 1e-5],
                         "phi": [0.84, 0.85], "version": ["0.1.0", "0.1.0"]})
    ds = DataSet("inertial", 1.0, "[0.7, 0.8, 0.9, 1.0]", 2, rows)
    assert ds.provenance().endswith("shearjam 0.1.0")
    ds.rows = rows.assign(errors_by=["0.2.0.dev0+gabc", "0.2.0.dev0+gabc"])
    assert ds.provenance().endswith("shearjam 0.1.0 (errors recomputed by 0.2.0.dev0+gabc)")
    ds.rows = rows.assign(errors_by=["0.2.0.dev0+gabc", None])
    assert ds.provenance().endswith(
        "shearjam 0.1.0 (errors of 1 of 2 rows recomputed by 0.2.0.dev0+gabc)")
    # development builds are counted, not listed; validation tables go by their number
    ds.rows = rows.assign(campaign=["v01-p03-2d-lin-N1000-1e-6", "v01-p01-2d-lin-N1000-fast"],
                          version=["0.1.0", "0.2.0.dev0+g1"],
                          errors_by=["0.2.0.dev0+g2", "0.2.0.dev0+g3.dirty"])
    text = ds.provenance()
    assert text.startswith("2 rows of p01, p03; ")
    assert text.endswith("shearjam 0.1.0, 0.2.0.dev0+g1 (errors recomputed by 0.2.0.dev0 "
                         "(2 builds))")


def test_sections_built_side_by_side_give_the_same_report(tmp_path: Path) -> None:
    folder = tmp_path / "results"
    folder.mkdir()
    for dim in (2, 3):
        synthetic_table(dim=dim, noise=0.02, seed=dim).assign(version="synthetic").to_csv(
            folder / f"synthetic-{dim}d.csv", index=False)
    serial = build_report(folder, tmp_path / "serial", n_bootstrap=2, workers=1)
    parallel = build_report(folder, tmp_path / "parallel", n_bootstrap=2, workers=2)
    assert parallel.page == serial.page
    numbers = [json.loads((tmp_path / run / "report.json").read_text())
               for run in ("serial", "parallel")]
    for entry in numbers:
        entry.pop("seconds")
    assert numbers[0] == numbers[1]
    assert [p.name for p in parallel.files] == [p.name for p in serial.files]
    assert "## D = 3" in serial.page
    with pytest.raises(ConfigError, match="workers"):
        build_report(folder, tmp_path / "bad", workers=0)


def test_collapse_by_size_fits_each_size_on_the_shared_points() -> None:
    """N = 4000 made with y_Phi = 1.3 (alpha kept at 2.5) on 8 of the 12 phi of N = 1000 (made
    with the theory's 1): each size's free fit on the 8 shared phi recovers its own exponent."""
    e = exponents(1.0)
    other = Exponents(e.x_phi, e.x_gamma, 1.3, 1.3 / e.alpha, e.z_phi, e.z_gamma)
    small = synthetic_table(dim=2, noise=0.02, seed=4, n=1000)
    shared = sorted(small["phi"].unique())[2:10]
    large = synthetic_table(dim=2, phis=shared, noise=0.02, seed=5, n=4000, exps=other)
    rows = pd.concat([small, large], ignore_index=True).assign(version="synthetic")
    ds = DataSet("inertial", 1.0, "[0.7, 0.8, 0.9, 1.0]", 2, rows)
    fits = collapse_by_size(ds, quantities=("S",), n_bootstrap=8, seed=2).set_index("n")
    assert set(fits.index) == {1000, 4000} and (fits["points"] == 8 * 7).all()
    assert fits.loc[4000, "vs"] == 1000 and fits.loc[1000, "vs"] == 4000
    assert (fits["skipped"] == "").all() and not fits["at_overlap_limit"].any()
    for n, target in ((1000, 1.0), (4000, 1.3)):
        got, err = fits.loc[n, "y_phi"], fits.loc[n, "y_phi_err"]
        assert abs(got - target) < 4 * err + 0.05, (n, got, err)
    assert abs(fits.loc[4000, "y_phi"] - fits.loc[1000, "y_phi"]) > 0.2
