"""Figures of the paper from a summary table: Fig. 1 (collapse), Fig. 2 (viscosity), Fig. 3
(omega envelope) and a raw first look. Each is saved as PNG and PDF.

Figures are made with the object-oriented API on an Agg canvas (no pyplot, no global backend
switch), so they work headless and do not disturb an interactive session. ``*_figure``
functions return the Figure; ``plot_*`` functions save them and return the written paths.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from shearjam._files import atomic_write
from shearjam.analysis.collapse import (
    EnvelopeFit,
    InsufficientDataError,
    ViscosityFit,
    fit_omega_envelope,
    fit_viscosity,
)
from shearjam.analysis.theory import (
    PHI_J,
    QUANTITIES,
    THEORY_CLASS,
    Amplitudes,
    Exponents,
    derived_exponents,
    exponents,
    phi_j_for,
    scale,
    scaling_limits,
    table_delta,
    table_dynamics,
    table_exponents,
)
from shearjam.errors import ConfigError

FORMATS = ("png", "pdf")
_MARKERS = {2: "o", 3: "s", 4: "^"}
_NAMES = {"T": "granular temperature $T$", "S": "shear stress $S$",
          "omega": r"frequency $\omega$"}
_SYMBOL = {"T": "T", "S": "S", "omega": r"\omega"}
_LETTER = {"T": "a", "S": "b", "omega": "c"}
_AXIS = {  # (x label, y label) of the scaled plots, in the paper's notation
    "T": (r"$t_D\,\dot\gamma/|\Phi|^{x_\Phi/x_\gamma}$", r"$T/(A_{T,D}\,|\Phi|^{x_\Phi})$"),
    "S": (r"$s_D\,\dot\gamma/|\Phi|^{y_\Phi/y_\gamma}$", r"$S/(A_{S,D}\,|\Phi|^{y_\Phi})$"),
    "omega": (r"$w_D\,\dot\gamma/|\Phi|^{z_\Phi/z_\gamma}$",
              r"$\omega/(A_{w,D}\,|\Phi|^{z_\Phi})$"),
}
#: units of the plotted quantities (docs/model.md, section 1: m = sigma_0 = eta = k = 1, the
#: time unit tau = m/eta); D is the dimension
UNITS = {"T": r"m\,\sigma_0^2/\tau^2", "S": r"m\,\sigma_0^{2-D}/\tau^2",
         "omega": r"1/\tau", "rate": r"1/\tau", "bagnold": r"m\,\sigma_0^{2-D}",
         "viscosity": r"m\,\sigma_0^{2-D}/\tau", "length": r"\sigma_0",
         "speed": r"\sigma_0/\tau"}


def unit_label(label: str, quantity: str | None = None) -> str:
    """An axis label with its units (``UNITS[quantity]``), or '(dimensionless)' for None."""
    return (f"{label} (dimensionless)" if quantity is None
            else f"{label} (units ${UNITS[quantity]}$)")


def quantity_symbol(quantity: str) -> str:
    """The TeX symbol of an observable column (``omega``: ``\\omega``; others as they are)."""
    return _SYMBOL.get(quantity, quantity)


RATE_LABEL = unit_label(r"shear rate $\dot\gamma$", "rate")


def new_figure(ncols: int = 1, width: float = 6.4,
               height: float = 4.8) -> tuple[Figure, list[Axes]]:
    """A Figure on an Agg canvas with ncols side-by-side Axes."""
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, list(axes)


def save_figure(fig: Figure, out_dir: str | Path, stem: str,
                formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write fig as out_dir/stem.<format> for each format (each whole or not at all); the
    paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [atomic_write(out / f"{stem}.{fmt}",
                         lambda tmp, fmt=fmt: fig.savefig(tmp, dpi=120, format=fmt))
            for fmt in formats]


#: tick mantissas for a log axis of under two decades, sparsest first
_LOG_SUBS = ((1.0, 2.0, 5.0), (1.0, 2.0, 3.0, 5.0), (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0))


def _log_subs(lo: float, hi: float) -> tuple[float, ...] | None:
    """The sparsest mantissas that put two ticks or more in [lo, hi] (with fewer than two,
    matplotlib falls back to linear ticks, whose labels collide on a log axis); None if none
    does."""
    decades = range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
    for subs in _LOG_SUBS:
        if sum(lo <= m * 10.0**k <= hi for k in decades for m in subs) >= 2:
            return subs
    return None


def _log_axes(ax: Axes) -> None:
    """Log-log axes; on an axis spanning under two decades, plain labels at 1, 2, 5 x 10^k
    (more mantissas where the span holds fewer than two of those)."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        subs = _log_subs(lo, hi) if lo > 0 and hi / lo < 100 else None
        if subs is not None:
            axis.set_major_locator(LogLocator(base=10, subs=subs))
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())


def _legend(ax: Axes, many: bool = False) -> None:
    if ax.get_legend_handles_labels()[0]:
        if many:
            ax.legend(fontsize=6, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                      title="volume fraction", title_fontsize=7)
        else:
            ax.legend(fontsize=8)


def _dims(df: pd.DataFrame) -> list[int]:
    return sorted(int(d) for d in pd.unique(df["dim"]))


def _colors(n: int, cmap: str = "viridis") -> np.ndarray:
    if n <= 0:  # nothing to draw (e.g. a single point, no rate with data)
        return np.empty((0, 4))
    return colormaps[cmap](np.linspace(0.0, 0.9, n))


def _guide(ax: Axes, x0: float, x1: float, power: float, style: str, label: str) -> None:
    """The line y = x^power (unit prefactor, as in the scaling limits) for x in [x0, x1]."""
    if not (np.isfinite(x0) and np.isfinite(x1) and x1 > x0 > 0):
        return
    x = np.geomspace(x0, x1, 50)
    ax.plot(x, x**power, style, color="k", lw=1.2, label=label)


def _power_label(power: float) -> str:
    if power == 0:
        return "1"
    if power == 1:
        return "$x$"
    return f"$x^{{{power:.3g}}}$"


# --- Fig. 1: collapse --------------------------------------------------------------------------

def collapse_figure(scaled: pd.DataFrame, quantity: str, exps: Exponents,
                    dynamics: str = "inertial") -> Figure:
    """Fig. 1: scaled quantity ('T', 'S' or 'omega') of every (D, phi) curve, log-log, with the
    guide lines of the scaling limits of ``dynamics``: unjammed (dotted: Bagnold, or Newtonian
    for overdamped and drag dynamics), jammed (dashed), critical (solid).

    scaled: a table from ``theory.scale``.
    """
    suffix = QUANTITIES[quantity][4]
    xcol, ycol = f"x_{suffix}", f"y_{suffix}"
    fig, (ax,) = new_figure(width=8.0, height=5.5)
    if xcol in scaled:
        data = scaled[scaled["branch"].isin(["+", "-"]) & (scaled[xcol] > 0) & (scaled[ycol] > 0)]
    else:
        data = scaled.iloc[:0]
    groups = list(data.groupby(["dim", "phi"]))
    colors = _colors(len(groups), "turbo")
    for color, ((dim, phi), g) in zip(colors, groups, strict=True):
        g = g.sort_values("rate")
        jammed = g["branch"].iloc[0] == "+"
        label = (rf"$\phi$ = {phi:.5g}" if data["dim"].nunique() == 1
                 else rf"D = {int(dim)}, $\phi$ = {phi:.5g}")
        ax.plot(g[xcol], g[ycol], marker=_MARKERS.get(int(dim), "D"), ms=4, lw=0.6,
                color=color, mfc=color if jammed else "none", label=label)
    if len(data):
        lim = scaling_limits(exps, dynamics)[quantity]
        x0, x1 = float(data[xcol].min()), float(data[xcol].max())
        flow = "Bagnold" if THEORY_CLASS[dynamics] == "inertial" else "Newtonian"
        _guide(ax, x0, min(x1, 1.0), lim["-"], ":", f"{flow} {_power_label(lim['-'])}")
        _guide(ax, x0, min(x1, 1.0), lim["+"], "--", f"jammed {_power_label(lim['+'])}")
        _guide(ax, max(x0, 1.0), x1, lim["inf"], "-", f"critical {_power_label(lim['inf'])}")
        ax.set_xscale("log")
        ax.set_yscale("log")
    xlabel, ylabel = _AXIS[quantity]
    ax.set_xlabel(unit_label(xlabel))
    ax.set_ylabel(unit_label(ylabel))
    ax.set_title(f"Fig. 1({_LETTER[quantity]}): scaling collapse of the {_NAMES[quantity]} "
                 "(open: $\\phi<\\phi_J$, filled: $\\phi>\\phi_J$)", fontsize=10)
    _legend(ax, many=True)
    return fig


def _known_dims(df: pd.DataFrame, phi_j: float | dict[int, float] | None) -> pd.DataFrame:
    """Rows of the dimensions whose phi_J is known (given or the paper's); warn about others."""
    keep = []
    for dim in _dims(df):
        try:
            phi_j_for(dim, phi_j)
            keep.append(dim)
        except ConfigError:
            warnings.warn(f"no phi_J for dim = {dim}: left out of the collapse plot",
                          stacklevel=3)
    return df[df["dim"].isin(keep)]


def plot_collapse(df: pd.DataFrame, out_dir: str | Path,
                  phi_j: float | dict[int, float] | None = None, exps: Exponents | None = None,
                  amplitudes: Amplitudes | dict[int, Amplitudes] | None = None,
                  quantities: Iterable[str] = ("T", "S", "omega"),
                  formats: Sequence[str] = FORMATS) -> list[Path]:
    """Fig. 1 (a) T, (b) S, (c) omega collapsed, all dimensions on one plot per quantity.

    phi_j, exps, amplitudes: as in ``theory.scale`` (default: the paper's). Writes
    collapse_<quantity>.<fmt>.
    """
    data = _known_dims(df, phi_j)
    scaled = scale(data, phi_j=phi_j, exps=exps, amplitudes=amplitudes)
    dynamics = table_dynamics(data)
    guide_exps = exps or table_exponents(data)
    paths: list[Path] = []
    for q in quantities:
        if q not in df.columns:
            continue
        paths += save_figure(collapse_figure(scaled, q, guide_exps, dynamics), out_dir,
                             f"collapse_{q}", formats)
    return paths


# --- Fig. 2: viscosity -------------------------------------------------------------------------

def _bagnold_rows(df: pd.DataFrame, dim: int, phi_j: float) -> pd.DataFrame:
    sub = df[(df["dim"] == dim) & (df["phi"] < phi_j) & (df["rate"] > 0) & (df["S"] > 0)].copy()
    sub["B"] = sub["S"] / sub["rate"] ** 2
    sub["B_err"] = sub["S_err"] / sub["rate"] ** 2 if "S_err" in sub else np.nan
    return sub


def _errorbar(ax: Axes, x: Any, y: Any, yerr: Any, **kw: Any) -> None:
    yerr = None if yerr is None or not np.all(np.isfinite(yerr)) else yerr
    ax.errorbar(x, y, yerr=yerr, ms=4, capsize=2, lw=0.8, **kw)


def viscosity_figures(df: pd.DataFrame, dim: int = 2, fit: ViscosityFit | None = None,
                      phi_j: float | None = None) -> tuple[Figure, Figure]:
    """Fig. 2: (a) mu/rate = S/rate^2 against |Phi| below phi_J for every rate, with the
    |Phi|^-beta line of the theory (beta = 4); (b) mu/rate against phi: with ``fit``, its
    plateau values (the points it fits) with the C/(phi_c - phi) fits and the power law,
    else the values at the lowest rate."""
    pj = phi_j_for(dim, phi_j)
    rows = _bagnold_rows(df, dim, pj)
    beta = -derived_exponents(exponents(table_delta(df[df["dim"] == dim])))["bagnold_viscosity"]
    fig_a, (ax_a,) = new_figure()
    rates = sorted(pd.unique(rows["rate"]), reverse=True)
    for color, rate in zip(_colors(len(rates), "plasma"), rates, strict=True):
        g = rows[rows["rate"] == rate].sort_values("phi")
        _errorbar(ax_a, pj - g["phi"], g["B"], g["B_err"], fmt="o-", color=color,
                  label=rf"$\dot\gamma$ = {rate:.2g}")
    if len(rows):
        absphi = np.geomspace((pj - rows["phi"]).min(), (pj - rows["phi"]).max(), 60)
        if fit is not None:
            # the fits are drawn over the points they were fitted to only: each diverges at
            # its own phi_J, which is not the phi_J this axis is measured from
            fitted = pj - fit.points["phi"].to_numpy(float)
            absphi = np.geomspace(fitted.min(), fitted.max(), 60)
            ref = fit.models["power_beta4"]
            ax_a.plot(absphi, ref.predict(pj - absphi), "k-", lw=1.2,
                      label=rf"fit $B|\phi_J-\phi|^{{-{beta:.3g}}}$, "
                            rf"$\phi_J$ = {ref.params['phi_J']:.5g}")
            free = fit.models["power"]
            own = free.params.get("phi_J", math.nan)
            if math.isfinite(own) and math.isfinite(free.params.get("beta", math.nan)):
                phi = pj - absphi
                below = phi < own
                ax_a.plot(absphi[below], free.predict(phi[below]), "k--", lw=1.0,
                          label=rf"fit, free $\beta$ = {free.params['beta']:.3g}"
                                rf" $\pm$ {free.errors['beta']:.2g}, "
                                rf"own $\phi_J$ = {own:.5g}")
        else:
            far = rows.loc[(pj - rows["phi"]).idxmax()]
            ax_a.plot(absphi, far["B"] * (absphi / (pj - far["phi"])) ** -beta, "k-",
                      lw=1.2, label=rf"$\propto|\Phi|^{{-{beta:.3g}}}$")
        _log_axes(ax_a)
    ax_a.set_xlabel(rf"$|\Phi| = \phi_J - \phi$ (dimensionless; $\phi_J$ = {pj:.5g})")
    ax_a.set_ylabel(unit_label(r"$\mu/\dot\gamma = S/\dot\gamma^2$", "bagnold"))
    ax_a.set_title(f"Fig. 2(a): Bagnold viscosity below $\\phi_J$, D = {dim}", fontsize=10)
    _legend(ax_a)

    fig_b, (ax_b,) = new_figure()
    if len(rows):
        if fit is not None:  # the points the models fit: each phi's plateau value
            g = fit.points.rename(columns={"value": "B", "err": "B_err"}).sort_values("phi")
            label = (rf"plateau values (at rates {g['rate'].min():.2g} .. "
                     rf"{g['rate'].max():.2g})")
        else:
            rate = min(rates)
            g = rows[rows["rate"] == rate].sort_values("phi")
            label = rf"data, $\dot\gamma$ = {rate:.2g}"
        _errorbar(ax_b, g["phi"], g["B"], g["B_err"], fmt="o", color="C0", label=label)
        if fit is not None:
            lo = float(g["phi"].min())
            for name, style in (("inverse_restricted", "k-"), ("inverse", "k:")):
                inv = fit.models[name]
                phi_c = inv.params["phi_c"]
                grid = np.linspace(lo, phi_c - 0.01 * (phi_c - lo), 200)
                ax_b.plot(grid, inv.predict(grid), style, lw=1.2,
                          label=rf"$C/(\phi_c-\phi)$, {inv.n_points} points: "
                                rf"$\phi_c$ = {phi_c:.4g}, $\chi^2$/dof = {inv.chi2_per_dof:.3g}")
            ax_b.axvline(fit.models["inverse_restricted"].params["phi_c"], color="k", ls="-.",
                         lw=0.8)
            pw = fit.models["power_beta4"]
            grid = np.linspace(lo, g["phi"].max(), 200)
            ax_b.plot(grid, pw.predict(grid), "r--", lw=1.0,
                      label=rf"$B|\phi_J-\phi|^{{-{beta:.3g}}}$: "
                            rf"$\chi^2$/dof = {pw.chi2_per_dof:.3g}")
        ax_b.axvline(pj, color="grey", ls="--", lw=0.8, label=rf"$\phi_J$ = {pj:.5g}")
        ax_b.set_yscale("log")
    ax_b.set_xlabel(unit_label(r"volume fraction $\phi$"))
    ax_b.set_ylabel(unit_label(r"$\mu/\dot\gamma = S/\dot\gamma^2$", "bagnold"))
    ax_b.set_title(f"Fig. 2(b): viscosity against $\\phi$ vs $(\\phi_c-\\phi)^{{-1}}$, D = {dim}",
                   fontsize=10)
    _legend(ax_b)
    return fig_a, fig_b


BAGNOLD_UNITS = unit_label(r"$S/\dot\gamma^2$", "bagnold")


def _capped_curve(ax: Axes, x: np.ndarray, y: np.ndarray, cap: float, *args: Any,
                  **kwargs: Any) -> None:
    """Plot y(x) only where it is finite, positive and below ``cap`` (a divergence is
    drawn up to the axis' top, never beyond it)."""
    ok = np.isfinite(y) & (y > 0) & (y <= cap)
    if ok.any():
        ax.plot(x[ok], y[ok], *args, **kwargs)


def fig2b_figure(result: Any) -> Figure:
    """The paper's Fig. 2(b) from ``limits.fig2b``: the Bagnold plateaus against phi, the
    inverse law C/(phi_c - phi) at the paper's phi_c, fitted below it, and the divergence
    B|phi_J - phi|^-beta at phi_J; each curve ends where it leaves the axes."""
    fig, (ax,) = new_figure()
    pts = result.points
    y, err = pts["value"].to_numpy(float), pts["err"].to_numpy(float)
    lo_y, hi_y = float(y.min()), float(np.max(y + err))
    cap = 3.0 * hi_y
    lo_phi = float(pts["phi"].min())
    span = result.phi_j - lo_phi
    beyond = pts["phi"] >= result.phi_c
    _errorbar(ax, pts["phi"][~beyond], y[~beyond], err[~beyond], fmt="o", color="C0",
              label=rf"plateau values below $\phi_c$ (rates {pts['rate'].min():.2g} .. "
                    rf"{pts['rate'].max():.2g})")
    if beyond.any():
        _errorbar(ax, pts["phi"][beyond], y[beyond], err[beyond], fmt="s", color="C3",
                  label=r"plateau values at $\phi \geq \phi_c$: finite")
    grid = np.linspace(lo_phi - 0.05 * span, result.phi_j, 400)
    inv = result.inverse
    if inv is not None:
        g = grid[grid < result.phi_c]
        _capped_curve(ax, g, inv.predict(g), cap, "k-", lw=1.2,
                      label=rf"$C/(\phi_c-\phi)$, $\phi_c$ = {result.phi_c:g} (the paper's), "
                            rf"{inv.n_points} points: $\chi^2$/dof = {inv.chi2_per_dof:.3g}")
    pw = result.power
    beta = pw.params["beta"]
    g = grid[grid < result.phi_j]
    _capped_curve(ax, g, pw.predict(g), cap, "r--", lw=1.2,
                  label=rf"$B|\phi_J-\phi|^{{-{beta:g}}}$, $\phi_J$ = {result.phi_j:.5g}, "
                        rf"{pw.n_points} points: $\chi^2$/dof = {pw.chi2_per_dof:.3g}")
    ax.axvline(result.phi_c, color="k", ls="-.", lw=0.8, label=rf"$\phi_c$ = {result.phi_c:g}")
    ax.axvline(result.phi_j, color="grey", ls="--", lw=0.8,
               label=rf"$\phi_J$ = {result.phi_j:.5g}")
    ax.set_yscale("log")
    ax.set_ylim(0.5 * lo_y, cap)
    ax.set_xlabel(r"volume fraction $\phi$ (dimensionless)")
    ax.set_ylabel(BAGNOLD_UNITS)
    ax.set_title(f"Fig. 2(b): divergence at $\\phi_c$ = {result.phi_c:g} or at $\\phi_J$, "
                 f"D = {result.dim}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    return fig


def local_exponent_figure(result: Any, marks: Mapping[str, float],
                          lines: Mapping[str, float], max_pairs: int = 6,
                          max_err: float = 0.5) -> Figure:
    """d ln Q / d ln gammadot (``limits.local_rate_exponents``) against phi, one curve per
    pair of neighbouring rates (at most ``max_pairs``, evenly spread over those measured at
    three or more phi), one panel per system size; points whose error exceeds ``max_err``
    are not drawn (two-point slopes at the lowest rates near phi_J can be that noisy).
    ``marks``: phi_J values (label -> phi, vertical lines), ``lines``: reference exponents
    (label -> value, horizontal)."""
    table = result.table[result.table["err"] <= max_err]
    sizes = sorted(pd.unique(result.table["n"]))
    fig, axes = new_figure(ncols=max(len(sizes), 1), width=5.2, height=4.4)
    every = result.pairs()
    colors = dict(zip(every, _colors(len(every), "viridis"), strict=True))
    for ax, n in zip(axes, sizes, strict=False):
        t = table[table["n"] == n]
        counts = t.groupby(["rate_lo", "rate_hi"]).size()
        pairs = [p for p in every if counts.get(p, 0) >= 3]
        if len(pairs) > max_pairs:
            pairs = [pairs[int(round(i))] for i in np.linspace(0, len(pairs) - 1, max_pairs)]
        shown = []
        for pair in pairs:
            g = t[(t["rate_lo"] == pair[0]) & (t["rate_hi"] == pair[1])].sort_values("phi")
            if len(g) < 2:
                continue
            shown.append(g)
            _errorbar(ax, g["phi"], g["slope"], g["err"], fmt="o-", color=colors[pair],
                      label=rf"$\dot\gamma$ = {pair[0]:.2g} .. {pair[1]:.2g}")
        for k, (label, value) in enumerate(lines.items()):
            ax.axhline(value, color="k", lw=0.8, ls=(":", "--", "-.")[k % 3], label=label)
        for k, (label, value) in enumerate(marks.items()):
            ax.axvline(value, color=f"C{k + 3}", lw=0.8, ls="--", label=label)
        if shown:
            both = pd.concat(shown)
            lo = min(float((both["slope"] - both["err"]).min()), *lines.values())
            hi = max(float((both["slope"] + both["err"]).max()), *lines.values())
            pad = 0.05 * (hi - lo)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_xlabel(r"volume fraction $\phi$ (dimensionless)")
        ax.set_ylabel(rf"local exponent $d\ln {quantity_symbol(result.quantity)}"
                      r"/d\ln\dot\gamma$ (dimensionless)")
        ax.set_title(f"N = {n}", fontsize=10)
        ax.legend(fontsize=6, loc="upper right")
    return fig


def yield_friction_figure(result: Any, marks: Mapping[str, float] | None = None) -> Figure:
    """(a) S_Y against Phi above phi_J (``limits.yield_and_friction``), with the S_yield
    branch fit and the theory's slope through it, drawn over the fitted points; (b) S/P
    against Phi at each rate."""
    fig, (ax_a, ax_b) = new_figure(ncols=2, width=5.6, height=4.4)
    ypts = result.yield_points
    on = ypts["on_plateau"].astype(bool)
    _errorbar(ax_a, ypts["Phi"][on], ypts["S_Y"][on], ypts["err"][on], fmt="o", color="C0",
              label="on the plateau (the two lowest rates agree)")
    if (~on).any():
        _errorbar(ax_a, ypts["Phi"][~on], ypts["S_Y"][~on], ypts["err"][~on], fmt="o",
                  color="C0", mfc="none", label="lowest rate, not yet on the plateau")
    fit = result.fit
    if fit.determined and on.sum() >= 2:
        x = ypts["Phi"][on].to_numpy(float)
        yv = ypts["S_Y"][on].to_numpy(float)
        grid = np.geomspace(x.min(), x.max(), 50)
        mid = math.exp(np.mean(np.log(x)))
        amp = math.exp(np.mean(np.log(yv) - fit.exponent * np.log(x)))
        ax_a.plot(grid, amp * grid**fit.exponent, "k-", lw=1.2,
                  label=rf"fit $\propto\Phi^{{{fit.exponent:.3f}\pm{fit.error:.3f}}}$")
        ymid = amp * mid**fit.exponent
        ax_a.plot(grid, ymid * (grid / mid) ** result.theory, "r--", lw=1.0,
                  label=rf"theory $\propto\Phi^{{{result.theory:g}}}$")
    if len(ypts):
        _log_axes(ax_a)
    ax_a.set_xlabel(rf"$\Phi = \phi - \phi_J$ (dimensionless; $\phi_J$ = {result.phi_j:.5g})")
    ax_a.set_ylabel(unit_label(r"yield stress $S_Y$", "S"))
    ax_a.set_title(f"(a) yield stress, N = {result.n}", fontsize=10)
    ax_a.legend(fontsize=7)
    fr = result.friction
    rates = sorted(pd.unique(fr["rate"]))
    for color, rate in zip(_colors(len(rates), "plasma"), rates, strict=True):
        g = fr[fr["rate"] == rate].sort_values("phi")
        if len(g) < 2:
            continue
        _errorbar(ax_b, g["Phi"], g["S_over_P"], g["err"], fmt="o-", color=color,
                  label=rf"$\dot\gamma$ = {rate:.2g}")
    ax_b.axvline(0.0, color="grey", lw=0.8, ls="--", label=rf"$\phi_J$ = {result.phi_j:.5g}")
    for k, (label, value) in enumerate((marks or {}).items()):
        ax_b.axvline(value - result.phi_j, color=f"C{k + 3}", lw=0.8, ls=":", label=label)
    ax_b.set_xlabel(rf"$\Phi = \phi - \phi_J$ (dimensionless; $\phi_J$ = {result.phi_j:.5g})")
    ax_b.set_ylabel(r"macroscopic friction $S/P$ (dimensionless)")
    ax_b.set_title(f"(b) stress ratio, N = {result.n}", fontsize=10)
    ax_b.legend(fontsize=6, ncol=2)
    return fig


def bagnold_beta_figure(result: Any, beta_theory: float = 4.0,
                        beta_vot: tuple[float, float] | None = None) -> Figure:
    """The effective Bagnold exponent between neighbouring plateau points
    (``limits.bagnold_beta_by_size``) against |Phi|, per system size (colour) and phi_J
    (marker); horizontal bars span the pair of points."""
    table = result.table
    fig, (ax,) = new_figure()
    sizes = sorted(pd.unique(table["n"]))
    markers = dict(zip(result.phi_j, ("o", "s", "^", "D"), strict=False))
    for k, n in enumerate(sizes):
        for label, g in table[table["n"] == n].groupby("phi_j_label", sort=False):
            x = g["abs_phi"].to_numpy(float)
            xerr = np.vstack([x - g["abs_phi_lo"], g["abs_phi_hi"] - x])
            filled = label == next(iter(result.phi_j))
            ax.errorbar(x, g["beta"], yerr=g["err"], xerr=xerr, fmt=markers.get(label, "o"),
                        color=f"C{k}", mfc=f"C{k}" if filled else "none", ms=5, capsize=2,
                        lw=0.8, label=rf"N = {n}, $\phi_J$ = {result.phi_j[label]:.5g} "
                                      f"({label})")
    ax.axhline(beta_theory, color="k", ls="--", lw=1.0,
               label=rf"theory $\beta$ = {beta_theory:g}")
    if beta_vot is not None:
        v, e = beta_vot
        ax.axhspan(v - e, v + e, color="0.8", alpha=0.5,
                   label=rf"Vågberg et al. (2016): $\beta$ = {v:g} $\pm$ {e:g}")
    if len(table):
        ax.set_xscale("log")
    ax.set_xlabel(r"$|\Phi| = \phi_J - \phi$ (dimensionless; geometric mean of the pair)")
    ax.set_ylabel(r"$\beta_{\rm eff} = -\Delta\ln(S/\dot\gamma^2)/\Delta\ln|\Phi|$"
                  " (dimensionless)")
    ax.set_title("Effective Bagnold exponent between neighbouring plateaus", fontsize=10)
    ax.legend(fontsize=7)
    return fig


def _fits_by_dim(df: pd.DataFrame, fit: Any, make: Callable[[int], Any]) -> dict[int, Any]:
    """Per dimension: the given fit (one object or a dict by dim), else make(dim) when the data
    allow it, else None."""
    out: dict[int, Any] = {}
    for dim in _dims(df):
        given = fit.get(dim) if isinstance(fit, Mapping) else fit
        if given is None or getattr(given, "dim", dim) != dim:
            try:
                given = make(dim)
            except InsufficientDataError:
                given = None
        out[dim] = given
    return out


def plot_viscosity(df: pd.DataFrame, out_dir: str | Path,
                   fit: ViscosityFit | Mapping[int, ViscosityFit] | None = None,
                   phi_j: float | dict[int, float] | None = None,
                   formats: Sequence[str] = FORMATS) -> list[Path]:
    """Fig. 2 per dimension with a known phi_J: viscosity_a_D<d>, viscosity_b_D<d>.

    fit: a ``ViscosityFit`` (or a dict by dimension); default: ``fit_viscosity`` where the data
    allow it, otherwise only the data and the theory's line are drawn.
    """
    paths: list[Path] = []
    data = _known_dims(df, phi_j)
    fits = _fits_by_dim(data, fit, lambda d: fit_viscosity(data, d, phi_j=phi_j_for(d, phi_j)))
    for dim, f in fits.items():
        fig_a, fig_b = viscosity_figures(data, dim, f, phi_j_for(dim, phi_j))
        paths += save_figure(fig_a, out_dir, f"viscosity_a_D{dim}", formats)
        paths += save_figure(fig_b, out_dir, f"viscosity_b_D{dim}", formats)
    return paths


# --- Fig. 3: omega in the jammed phase ---------------------------------------------------------

def omega_figure(df: pd.DataFrame, dim: int = 2, fit: EnvelopeFit | None = None,
                 phi_j: float | None = None) -> Figure:
    """Fig. 3: omega against Phi above phi_J for every rate, with the Phi^z_phi envelope
    (the fit when given, else the theory's slope through the lowest-rate data)."""
    pj = phi_j_for(dim, phi_j)
    rows = df[(df["dim"] == dim) & (df["phi"] > pj) & (df["rate"] > 0) & (df["omega"] > 0)]
    z = exponents(table_delta(df[df["dim"] == dim])).z_phi
    fig, (ax,) = new_figure()
    rates = sorted(pd.unique(rows["rate"]), reverse=True)
    for color, rate in zip(_colors(len(rates), "plasma"), rates, strict=True):
        g = rows[rows["rate"] == rate].sort_values("phi")
        _errorbar(ax, g["phi"] - pj, g["omega"], g.get("omega_err"), fmt="o-", color=color,
                  label=rf"$\dot\gamma$ = {rate:.2g}")
    if len(rows):
        Phi = np.geomspace((rows["phi"] - pj).min(), (rows["phi"] - pj).max(), 60)
        if fit is not None:
            ax.plot(Phi, fit.fit.predict(pj + Phi), "k-", lw=1.2,
                    label=rf"fit $A_w\Phi^{{z_\Phi}}$, $z_\Phi$ = {fit.fit.params['z_phi']:.3g}"
                          rf" $\pm$ {fit.fit.errors['z_phi']:.2g}")
        low = rows[rows["rate"] == min(rates)]
        far = low.loc[(low["phi"] - pj).idxmax()]
        ax.plot(Phi, far["omega"] * (Phi / (far["phi"] - pj)) ** z, "k--", lw=1.0,
                label=rf"theory $\propto\Phi^{{{z:.3g}}}$")
        _log_axes(ax)
    ax.set_xlabel(rf"$\Phi = \phi - \phi_J$ (dimensionless; $\phi_J$ = {pj:.5g})")
    ax.set_ylabel(unit_label(r"$\omega = \dot\gamma S/(nT)$", "omega"))
    ax.set_title(f"Fig. 3: $\\omega$ in the jammed phase, D = {dim}", fontsize=10)
    _legend(ax)
    return fig


def plot_omega(df: pd.DataFrame, out_dir: str | Path,
               fit: EnvelopeFit | Mapping[int, EnvelopeFit] | None = None,
               phi_j: float | dict[int, float] | None = None,
               formats: Sequence[str] = FORMATS) -> list[Path]:
    """Fig. 3 per dimension with a known phi_J: omega_D<d>. fit: as in ``plot_viscosity``."""
    paths: list[Path] = []
    data = _known_dims(df, phi_j)
    fits = _fits_by_dim(data, fit,
                        lambda d: fit_omega_envelope(data, d, phi_j=phi_j_for(d, phi_j)))
    for dim, f in fits.items():
        paths += save_figure(omega_figure(data, dim, f, phi_j_for(dim, phi_j)), out_dir,
                             f"omega_D{dim}", formats)
    return paths


# --- raw data ----------------------------------------------------------------------------------

def raw_figure(df: pd.DataFrame, dim: int) -> Figure:
    """T, S and omega against the shear rate, one curve per phi, log-log (unscaled data)."""
    rows = df[(df["dim"] == dim) & (df["rate"] > 0)]
    quantities = [q for q in QUANTITIES if q in rows.columns]
    fig, axes = new_figure(ncols=max(len(quantities), 1), width=4.6, height=4.2)
    phis = sorted(pd.unique(rows["phi"]))
    pj = PHI_J.get(dim)
    for ax, q in zip(axes, quantities, strict=False):
        for color, phi in zip(_colors(len(phis)), phis, strict=True):
            g = rows[(rows["phi"] == phi) & (rows[q] > 0)].sort_values("rate")
            if len(g):
                _errorbar(ax, g["rate"], g[q], g.get(f"{q}_err"), fmt="o-", color=color,
                          label=f"$\\phi$ = {phi:.4g}")
        if ax.has_data():
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(RATE_LABEL)
        ax.set_ylabel(unit_label(f"${_SYMBOL[q]}$", q))
        ax.set_title(_NAMES[q], fontsize=10)
    _legend(axes[-1])
    jam = f", paper $\\phi_J$ = {pj}" if pj else ""
    fig.suptitle(f"Raw data against shear rate, D = {dim}{jam}")
    return fig


def plot_raw(df: pd.DataFrame, out_dir: str | Path,
             formats: Sequence[str] = FORMATS) -> list[Path]:
    """One raw figure per dimension: raw_D<d>."""
    paths: list[Path] = []
    for dim in _dims(df):
        paths += save_figure(raw_figure(df, dim), out_dir, f"raw_D{dim}", formats)
    return paths



# --- rate ramps ----------------------------------------------------------------------------------

_BRANCH_STYLE = {"down": ("v-", "C0", "rate going down"), "up": ("^-", "C3", "rate going up")}


def flow_curve_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """The flow curve of a rate ramp (``ramp.flow_table``): S, S/gammadot^2 and T against the
    rate, the stages joined in the order they ran, down and up branches apart; the band of
    the record-by-record stress (5 % to 95 %) shows where the flow is intermittent."""
    fig, axes = new_figure(ncols=3, width=4.4, height=4.0)
    from shearjam.ramp import branches

    t = table.sort_values("stage")
    branch = branches(t)
    columns = (("S", "shear stress $S$"), ("bagnold", r"$S/\dot\gamma^2$"),
               ("T", "granular temperature $T$"))
    for ax, (col, name) in zip(axes, columns, strict=True):
        for key, (fmt, color, label) in _BRANCH_STYLE.items():
            # a branch joins the stage it set out from, so the curve has no gaps
            rows = t[(branch == key) | (branch.shift(-1) == key)]
            if rows.empty:
                continue
            err = rows[f"{col}_err"] if f"{col}_err" in rows else (
                rows["S_err"] / rows["rate"] ** 2 if col == "bagnold" else None)
            _errorbar(ax, rows["rate"], rows[col], err, fmt=fmt, color=color, label=label)
            if col == "S" and {"S_q05", "S_q95"} <= set(rows.columns):
                ax.fill_between(rows["rate"], rows["S_q05"], rows["S_q95"], color=color,
                                alpha=0.12, lw=0)
        if ax.has_data():
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(RATE_LABEL)
        ax.set_title(name, fontsize=10)
    axes[0].set_ylabel(unit_label("$S$ (band: 5-95 % of the records)", "S"))
    _legend(axes[0])
    fig.suptitle(title or "Flow curve of a rate ramp")
    return fig


def plot_flow_curve(table: pd.DataFrame, out_dir: str | Path, title: str = "",
                    formats: Sequence[str] = FORMATS) -> list[Path]:
    """``flow_curve_figure`` saved as out_dir/flowcurve.<format>."""
    return save_figure(flow_curve_figure(table, title), out_dir, "flowcurve", formats)

def strain_trace_figure(trace: pd.DataFrame, title: str = "") -> Figure:
    """A rate ramp along its accumulated strain (``ramp.strain_trace``): block means of S
    (log scale) and Z, each stage in the colour of its rate, its discarded equilibration
    paler, a dashed line where a stage begins. A stage that relaxes towards one value and a
    flow that switches between two show here, where the flow curve has one point each."""
    fig = Figure(figsize=(9.0, 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax_s, ax_z = fig.subplots(2, 1, sharex=True)
    if not trace.empty:
        rates = np.log10(trace["rate"].to_numpy(float))
        lo, hi = rates.min(), max(rates.max(), rates.min() + 1e-12)
        cmap = colormaps["viridis"]
        for _, g in trace.groupby("stage", sort=True):
            rate = float(g["rate"].iloc[0])
            color = cmap(0.9 * (np.log10(rate) - lo) / (hi - lo))
            start = float(g["strain"].iloc[0] - g["stage_strain"].iloc[0])
            for ax in (ax_s, ax_z):
                ax.axvline(start, color="0.75", lw=0.6, ls="--")
            for transient, part in g.groupby("transient"):
                alpha = 0.35 if transient else 1.0
                ax_s.plot(part["strain"], part["S"], ".", ms=3, color=color, alpha=alpha)
                ax_z.plot(part["strain"], part["Z"], ".", ms=3, color=color, alpha=alpha)
            ax_s.annotate(f"{rate:.0e}", (start, 1.0), xycoords=("data", "axes fraction"),
                          xytext=(2, -10), textcoords="offset points", fontsize=7)
        if (trace["S"] > 0).any():
            ax_s.set_yscale("log")
    ax_s.set_ylabel(unit_label("shear stress $S$, block means", "S"))
    ax_z.set_ylabel(unit_label("coordination $Z$"))
    ax_z.set_xlabel(unit_label(r"strain $\gamma$ accumulated since the ramp began"))
    fig.suptitle(title or "Rate ramp along the strain (pale: discarded equilibration)")
    return fig


def plot_strain_trace(trace: pd.DataFrame, out_dir: str | Path, title: str = "",
                      formats: Sequence[str] = FORMATS) -> list[Path]:
    """``strain_trace_figure`` saved as out_dir/straintrace.<format>."""
    return save_figure(strain_trace_figure(trace, title), out_dir, "straintrace", formats)


#: The figure sets by name, as ``shearjam plot --which`` knows them.
PLOTS: dict[str, Callable[..., list[Path]]] = {
    "collapse": plot_collapse, "viscosity": plot_viscosity, "omega": plot_omega, "raw": plot_raw,
}


def plot_all(df: pd.DataFrame, out_dir: str | Path, which: Iterable[str] = tuple(PLOTS),
             **fits: Any) -> list[Path]:
    """Make the named figure sets ('collapse', 'viscosity', 'omega', 'raw').

    fits: optional viscosity= / omega= fits passed to those plots.
    """
    which = list(which)
    unknown = [w for w in which if w not in PLOTS]
    if unknown:
        raise ConfigError(f"unknown figure set(s) {unknown}; choose from {', '.join(PLOTS)}")
    paths: list[Path] = []
    for name in which:
        kwargs = {"fit": fits[name]} if fits.get(name) is not None else {}
        paths += PLOTS[name](df, out_dir, **kwargs)
    return paths
