"""Figures: written as PNG and PDF, not blank, with the expected axes and legends."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from shearjam.analysis import plots
from shearjam.analysis.collapse import fit_omega_envelope, fit_viscosity
from shearjam.analysis.theory import exponents, scale, synthetic_table
from shearjam.errors import ConfigError

PNG = ("png",)


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    phis2 = 0.84285 + np.array([-0.04, -0.02, -0.01, -0.005, -0.002, 0.002, 0.006, 0.02])
    phis3 = 0.64455 + np.array([-0.03, -0.01, -0.004, 0.003, 0.01, 0.03])
    rates = np.geomspace(5e-7, 5e-4, 5)
    return pd.concat([synthetic_table(dim=2, phis=phis2, rates=rates, seed=1),
                      synthetic_table(dim=3, phis=phis3, rates=rates, seed=2)],
                     ignore_index=True)


def assert_not_blank(path):
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert float(np.var(image[..., :3])) > 1e-3


def test_plot_collapse_writes_png_and_pdf(table, tmp_path):
    paths = plots.plot_collapse(table, tmp_path)
    assert sorted(p.name for p in paths) == sorted(
        f"collapse_{q}.{fmt}" for q in ("T", "S", "omega") for fmt in ("png", "pdf"))
    for p in paths:
        assert p.is_file() and p.stat().st_size > 1000
        if p.suffix == ".png":
            assert_not_blank(p)
    assert (tmp_path / "collapse_S.pdf").read_bytes().startswith(b"%PDF")


def test_collapse_figure_axes_and_legend(table):
    scaled = scale(table)
    fig = plots.collapse_figure(scaled, "S", exponents(1.0))
    ax = fig.axes[0]
    assert "s_D" in ax.get_xlabel() and "A_{S,D}" in ax.get_ylabel()
    assert "Fig. 1(b)" in ax.get_title() and "shear stress" in ax.get_title()
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for d in (2, 3):
        phi = table.loc[table["dim"] == d, "phi"].min()
        assert rf"D = {d}, $\phi$ = {phi:.5g}" in labels
    assert any(label.startswith("critical") and "0.4" in label for label in labels)
    assert any(label.startswith("Bagnold") for label in labels)
    assert any(label.startswith("jammed") for label in labels)
    t_fig = plots.collapse_figure(scaled, "T", exponents(1.0))
    t_labels = [t.get_text() for t in t_fig.axes[0].get_legend().get_texts()]
    assert "jammed $x$" in t_labels and any("1.2" in label for label in t_labels)


def test_collapse_guides_follow_the_dynamics():
    """Overdamped data: the unjammed guide is Newtonian (S_- ~ x, omega_- ~ 1), not Bagnold."""
    exps = exponents(1.0, "overdamped", beta=2.7)
    rates = np.geomspace(1e-6, 1e-3, 5)
    scaled = scale(synthetic_table(dim=2, rates=rates, exps=exps, dynamics="overdamped"),
                   exps=exps)
    labels = [t.get_text() for t in plots.collapse_figure(
        scaled, "S", exps, "overdamped").axes[0].get_legend().get_texts()]
    assert "Newtonian $x$" in labels and not any("Bagnold" in lb for lb in labels)
    inertial = [t.get_text() for t in plots.collapse_figure(
        scaled, "S", exps).axes[0].get_legend().get_texts()]
    assert "Bagnold $x^{2}$" in inertial


def test_viscosity_figures(table, tmp_path):
    fit = fit_viscosity(table, dim=2)
    fig_a, fig_b = plots.viscosity_figures(table, 2, fit)
    ax_a, ax_b = fig_a.axes[0], fig_b.axes[0]
    assert "Phi" in ax_a.get_xlabel() and "mu" in ax_a.get_ylabel()
    assert "Fig. 2(a)" in ax_a.get_title() and "Fig. 2(b)" in ax_b.get_title()
    assert ax_b.get_xlabel() == r"volume fraction $\phi$ (dimensionless)"
    legend_b = [t.get_text() for t in ax_b.get_legend().get_texts()]
    assert any("phi_c" in label for label in legend_b)
    # panel (b) shows the points the fit used, each phi's plateau value
    assert any(label.startswith("plateau values") for label in legend_b)
    shown = next(c for c in ax_b.containers if c.get_label().startswith("plateau"))
    assert sorted(shown.lines[0].get_xdata()) == pytest.approx(sorted(fit.points["phi"]))
    paths = plots.plot_viscosity(table, tmp_path, formats=PNG)
    assert sorted(p.name for p in paths) == ["viscosity_a_D2.png", "viscosity_a_D3.png",
                                             "viscosity_b_D2.png", "viscosity_b_D3.png"]
    for p in paths:
        assert_not_blank(p)


def test_omega_and_raw_figures(table, tmp_path):
    fig = plots.omega_figure(table, 2, fit_omega_envelope(table, dim=2, min_rates=1))
    ax = fig.axes[0]
    assert "omega" in ax.get_ylabel() and "Phi" in ax.get_xlabel() and "Fig. 3" in ax.get_title()
    assert any("z_" in t.get_text() for t in ax.get_legend().get_texts())
    raw = plots.raw_figure(table, 3)
    assert [a.get_ylabel() for a in raw.axes] == [
        r"$T$ (units $m\,\sigma_0^2/\tau^2$)", r"$S$ (units $m\,\sigma_0^{2-D}/\tau^2$)",
        r"$\omega$ (units $1/\tau$)"]
    assert all(a.get_xlabel() == plots.RATE_LABEL for a in raw.axes)
    assert "D = 3" in raw.get_suptitle()
    paths = plots.plot_all(table[table["dim"] == 2], tmp_path, which=["omega", "raw"])
    assert sorted(p.name for p in paths) == ["omega_D2.pdf", "omega_D2.png", "raw_D2.pdf",
                                             "raw_D2.png"]
    for p in paths:
        if p.suffix == ".png":
            assert_not_blank(p)


def test_unknown_figure_set_and_unknown_dimension(table, tmp_path):
    with pytest.raises(ConfigError, match="unknown figure set"):
        plots.plot_all(table, tmp_path, which=["collapse", "fig9"])
    five = table[table["dim"] == 2].assign(dim=5)
    with pytest.warns(UserWarning, match="dim = 5"):
        assert plots.plot_omega(five, tmp_path, formats=PNG) == []
    assert [p.name for p in plots.plot_raw(five, tmp_path, formats=PNG)] == ["raw_D5.png"]


def _figures_of_plot_all(df: pd.DataFrame, tmp_path, monkeypatch) -> dict[str, object]:
    made: dict[str, object] = {}

    def keep(fig, out_dir, stem, formats=plots.FORMATS):
        made[stem] = fig
        return []

    monkeypatch.setattr(plots, "save_figure", keep)
    plots.plot_all(df, tmp_path)
    return made


def test_every_axis_of_every_figure_has_units_and_readable_ticks(table, tmp_path, monkeypatch):
    made = _figures_of_plot_all(table, tmp_path, monkeypatch)
    assert {"collapse_S", "viscosity_a_D2", "omega_D2", "raw_D3"} <= set(made)
    for stem, fig in made.items():
        assert _colliding_tick_labels(fig) == [], stem
        for ax in fig.axes:
            if not ax.has_data():
                continue
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert "units" in label or "dimensionless" in label, (stem, label)


def _colliding_tick_labels(fig, gap_px: float = 3.0) -> list[tuple[str, str]]:
    """Pairs of drawn tick labels of one axis closer than ``gap_px`` (touching labels read
    as one number: '0.0350.0375')."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    pairs = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            labels = [t.label1 for t in axis.get_major_ticks() + axis.get_minor_ticks()
                      if lo <= t.get_loc() <= hi and t.label1.get_visible()
                      and t.label1.get_text()]
            boxes = [t.get_window_extent(renderer).expanded(1.0, 1.0).padded(gap_px / 2)
                     for t in labels]
            pairs += [(a.get_text(), b.get_text())
                      for i, (a, box_a) in enumerate(zip(labels, boxes, strict=True))
                      for b, box_b in zip(labels[i + 1:], boxes[i + 1:], strict=True)
                      if box_a.overlaps(box_b)]
    return pairs


def test_tick_labels_do_not_collide_on_a_narrow_log_axis():
    # the jammed side of a small demo: two phi within a factor 2.2 of Phi (0.017 .. 0.037)
    phis = 0.84285 + np.array([-0.02, -0.01, 0.0172, 0.0372])
    df = synthetic_table(dim=2, phis=phis, rates=np.array([1e-3, 3e-3, 1e-2]), seed=3)
    fig = plots.omega_figure(df, dim=2)
    assert _colliding_tick_labels(fig) == []
