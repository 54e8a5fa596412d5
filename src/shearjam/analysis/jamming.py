"""Analysis of jamming-point studies (``campaign.jam``): the distribution of phi_J per system
size and its finite-size scaling.

O'Hern et al. (PRE 68, 011306 (2003)) found that both the shift of the mean and the width of
the distribution of phi_J scale with the system's linear size: with omega = 1 / (nu D),

    <phi_J>(N) = phi_J(inf) - a N^(-omega),        w(N) = w_0 N^(-omega),

nu about 0.7 in 2D and 3D. Both are fitted here, each with its own omega, so that the width
gives an estimate of nu that does not lean on the extrapolation. Errors come from a bootstrap
over packings (resampled within each size; half the 16-84 % range of the refitted values,
robust to the heavy tails of an extrapolation), so they contain the packing-to-packing
scatter.
A fit that its data cannot constrain (too few sizes or packings, an exponent at the bound of
its range, an error as wide as that range) is reported as not determined, with the reason,
and carries no value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from shearjam.jsonable import to_jsonable

#: range of omega = 1 / (nu D) the fits may use
OMEGA_RANGE = (0.05, 2.0)
#: fewest sizes, and packings per size, for a free fit of the mean (3 parameters) and of the
#: width (2 parameters)
MIN_SIZES_MEAN = 4
MIN_SIZES_WIDTH = 3
MIN_PACKINGS = 3

#: published phi_J of isotropic jamming, by (D, mixture label of ``campaign.jam``): value,
#: error (None: not given), source. The paper's values are those of its sheared systems.
LITERATURE: dict[tuple[int, str], tuple[float, float | None, str]] = {
    (2, "1,1.4:0.5,0.5"): (0.842, 0.001, "O'Hern et al. 2003, N → ∞"),
    (3, "1:1"): (0.639, 0.001, "O'Hern et al. 2003, monodisperse, N → ∞"),
    (3, "1,1.4:0.5,0.5"): (0.648, 0.001, "O'Hern et al. 2003, N → ∞"),
    (2, "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25"): (0.84285, None, "Otsuki & Hayakawa 2009 (shear)"),
    (3, "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25"): (0.64455, None, "Otsuki & Hayakawa 2009 (shear)"),
    (4, "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25"): (0.4615, None, "Otsuki & Hayakawa 2009 (shear)"),
}


def size_statistics(table: pd.DataFrame) -> pd.DataFrame:
    """Per N of one study's packings: packings, mean phi_J and its standard error, the width
    w (standard deviation, ddof = 1) and its error w / sqrt(2 (n - 1)) (``_phi_statistics``),
    the mean rattler-free Z_nr at the jammed end and the mean rattler fraction."""
    by_size = table.groupby("n", sort=True)
    return _phi_statistics(table).assign(
        z_nr_mean=by_size["z_nr_jammed"].mean().to_numpy(),
        rattler_fraction=(table["rattlers"] / table["n"]).groupby(table["n"]).mean().to_numpy())


@dataclass
class ScalingFit:
    """One finite-size fit. quantity: "mean" (phi_J(inf) - a N^-omega) or "width"
    (w_0 N^-omega). value: phi_J(inf) or w_0; amplitude: a (mean only); nu = 1 / (omega D);
    *_err: half the 16-84 % range of the bootstrap over packings; chi2 / dof of the weighted fit.
    determined: False when the data cannot constrain it (then reason says why and the
    values are NaN)."""

    quantity: str
    dim: int
    sizes: int
    value: float = math.nan
    value_err: float = math.nan
    amplitude: float = math.nan
    amplitude_err: float = math.nan
    nu: float = math.nan
    nu_err: float = math.nan
    chi2: float = math.nan
    dof: int = 0
    determined: bool = False
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(asdict(self))

    def text(self) -> str:
        label = "phi_J(inf)" if self.quantity == "mean" else "w_0"
        if not self.determined:
            return f"{label}, nu: not determined ({self.reason})"
        return (f"{label} = {self.value:.5f} +- {self.value_err:.5f}, "
                f"nu = {self.nu:.2f} +- {self.nu_err:.2f} "
                f"(chi2/dof = {self.chi2:.2f} / {self.dof}, {self.sizes} sizes)")


def _mean_model(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    phi_inf, a, omega = p
    return phi_inf - a * n ** (-omega)


def _fit_mean(n: np.ndarray, y: np.ndarray, err: np.ndarray,
              start: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Weighted fit of the mean: from ``start`` (a bootstrap replica starts from the central
    fit), else from the best linear fit at each omega of a grid, the best of those."""
    starts = [start] if start is not None else []
    for omega in ([] if start is not None else np.linspace(0.2, 1.2, 11)):
        design = np.stack([np.ones_like(n), -n ** (-omega)], axis=1) / err[:, None]
        coef, *_ = np.linalg.lstsq(design, y / err, rcond=None)
        starts.append(np.array([coef[0], coef[1], omega]))
    best = None
    for p0 in starts:
        fit = least_squares(lambda p: (_mean_model(p, n) - y) / err, p0,
                            bounds=([-np.inf, -np.inf, OMEGA_RANGE[0]],
                                    [np.inf, np.inf, OMEGA_RANGE[1]]))
        chi2 = float(np.sum(fit.fun**2))
        if best is None or chi2 < best[1]:
            best = (fit.x, chi2)
    return best


def _fit_width(n: np.ndarray, w: np.ndarray, err: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted straight line of log w against log N: (log w_0, omega), chi2."""
    sigma = err / w
    design = np.stack([np.ones_like(n), -np.log(n)], axis=1) / sigma[:, None]
    coef, *_ = np.linalg.lstsq(design, np.log(w) / sigma, rcond=None)
    resid = (design @ coef - np.log(w) / sigma)
    return coef, float(np.sum(resid**2))


def _at_bound(omega: float) -> bool:
    lo, hi = OMEGA_RANGE
    return omega <= lo * 1.02 or omega >= hi * 0.98


def fit_finite_size(table: pd.DataFrame, dim: int, quantity: str = "mean",
                    n_bootstrap: int = 200, seed: int = 0) -> ScalingFit:
    """Fit the mean or the width of phi_J against N over the packings of ``table`` (one
    study: one D, mixture and protocol); errors from ``n_bootstrap`` resamplings of the
    packings within each size."""
    if quantity not in ("mean", "width"):
        raise ValueError(f"quantity must be 'mean' or 'width', got {quantity!r}")
    stats = size_statistics(table)
    usable = stats[stats["packings"] >= MIN_PACKINGS]
    need = MIN_SIZES_MEAN if quantity == "mean" else MIN_SIZES_WIDTH
    fit = ScalingFit(quantity, dim, len(usable))
    if len(usable) < need:
        fit.reason = (f"{len(usable)} sizes with >= {MIN_PACKINGS} packings; the fit needs "
                      f"{need}")
        return fit
    if (usable["width"] <= 0).any():
        fit.reason = "a size whose packings all have the same phi_J (zero width)"
        return fit
    sizes = usable["n"].to_numpy(float)

    def solve(stat: pd.DataFrame, start: np.ndarray | None = None
              ) -> tuple[np.ndarray, float]:
        if quantity == "mean":
            return _fit_mean(sizes, stat["phi_j_mean"].to_numpy(float),
                             stat["phi_j_sem"].to_numpy(float), start)
        return _fit_width(sizes, stat["width"].to_numpy(float),
                          stat["width_err"].to_numpy(float))

    params, chi2 = solve(usable)
    omega = float(params[-1])
    rng = np.random.default_rng(seed)
    groups = {n: g["phi_j"].to_numpy(float) for n, g in table.groupby("n")
              if int(n) in set(usable["n"])}
    samples = []
    for _ in range(n_bootstrap):
        resampled = pd.DataFrame([
            {"n": n, "phi_j": v} for n, phi in groups.items()
            for v in rng.choice(phi, size=phi.size, replace=True)])
        rstats = _phi_statistics(resampled)
        if (rstats["width"] <= 0).any():
            continue
        samples.append(solve(rstats, params)[0])
    fit.chi2 = chi2
    fit.dof = len(usable) - (3 if quantity == "mean" else 2)
    if quantity == "width" and not OMEGA_RANGE[0] <= omega <= OMEGA_RANGE[1]:
        fit.reason = f"the width's exponent omega = {omega:.3g} is outside {OMEGA_RANGE}"
        return fit
    if _at_bound(omega):
        fit.reason = f"omega = 1/(nu D) at the bound of its range {OMEGA_RANGE}"
        return fit
    boot = np.array(samples)
    if len(boot) < max(10, n_bootstrap // 2):
        fit.reason = "too few bootstrap resamplings could be fitted"
        return fit
    omegas = boot[:, -1]
    low, high = np.percentile(omegas, [16, 84])
    if high - low > 0.5 * (OMEGA_RANGE[1] - OMEGA_RANGE[0]) or np.mean(
            [_at_bound(o) for o in omegas]) > 0.16:
        fit.reason = (f"omega = 1/(nu D) spans {low:.2f} .. {high:.2f} over the bootstrap: "
                      "the sizes do not constrain it")
        return fit
    fit.nu = 1.0 / (omega * dim)
    fit.nu_err = _spread(1.0 / (omegas * dim))
    if quantity == "mean":
        fit.value, fit.amplitude = float(params[0]), float(params[1])
        fit.value_err = _spread(boot[:, 0])
        fit.amplitude_err = _spread(boot[:, 1])
    else:
        fit.value = float(np.exp(params[0]))
        fit.value_err = _spread(np.exp(boot[:, 0]))
    fit.determined = True
    return fit


def _spread(values: np.ndarray) -> float:
    """Half the 16-84 % range of bootstrap values: the standard deviation for a normal
    distribution, and not blown up by the few resamplings whose fit lands far away (the
    extrapolation's distribution has heavy tails)."""
    low, high = np.percentile(values, [16, 84])
    return float(0.5 * (high - low))


def _phi_statistics(df: pd.DataFrame) -> pd.DataFrame:
    """Per N: packings, mean phi_J, its standard error, the width and its error (NaN where
    a size has one packing); vectorised, as the bootstrap calls it for every replica."""
    g = df.groupby("n", sort=True)["phi_j"]
    count = g.count()
    width = g.std(ddof=1)
    return pd.DataFrame({"n": count.index.to_numpy().astype(int),
                         "packings": count.to_numpy(), "phi_j_mean": g.mean().to_numpy(),
                         "phi_j_sem": (width / np.sqrt(count)).to_numpy(),
                         "width": width.to_numpy(),
                         "width_err": (width / np.sqrt(2 * (count - 1))).to_numpy()})


@dataclass
class JamAnalysis:
    """A study's statistics per size, the two finite-size fits and the literature value of
    its mixture (None when there is none)."""

    dim: int
    mixture: str
    key: str
    stats: pd.DataFrame
    mean_fit: ScalingFit
    width_fit: ScalingFit
    literature: tuple[float, float | None, str] | None

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"dim": self.dim, "mixture": self.mixture,
                            "sizes": self.stats.to_dict(orient="records"),
                            "mean_fit": self.mean_fit.to_dict(),
                            "width_fit": self.width_fit.to_dict(),
                            "literature": self.literature,
                            "literature_distance": self.literature_distance()})

    def literature_distance(self) -> float | None:
        """(phi_J(inf) - literature) / combined error, when both are known."""
        if self.literature is None or not self.mean_fit.determined:
            return None
        value, err, _ = self.literature
        total = math.hypot(self.mean_fit.value_err, err or 0.0)
        return (self.mean_fit.value - value) / total if total > 0 else None

    def text(self) -> str:
        lines = [f"jamming points, D = {self.dim}, mixture {self.mixture} (diameters:fractions)",
                 "       N  packings   <phi_J>        sem        width    Z_nr  rattlers"]
        for r in self.stats.itertuples():
            lines.append(f"{r.n:8d}  {r.packings:8d}   {r.phi_j_mean:.5f}   "
                         f"{_num(r.phi_j_sem, '.5f'):>9s}   {_num(r.width, '.5f'):>9s}  "
                         f"{r.z_nr_mean:6.3f}  {100 * r.rattler_fraction:5.1f} %")
        lines.append("finite-size scaling <phi_J>(N) = phi_J(inf) - a N^(-1/(nu D)):")
        lines.append("  " + self.mean_fit.text())
        lines.append("width w(N) = w_0 N^(-1/(nu D)):")
        lines.append("  " + self.width_fit.text())
        if self.literature is not None:
            value, err, source = self.literature
            err_text = f" +- {err:g}" if err else ""
            dist = self.literature_distance()
            rel = f": {dist:+.1f} combined errors away" if dist is not None else ""
            lines.append(f"literature: {value:g}{err_text} ({source}){rel}")
        return "\n".join(lines)


def _num(value: float, spec: str) -> str:
    return "n/a" if not np.isfinite(value) else format(value, spec)


def analyze_jamming(table: pd.DataFrame, n_bootstrap: int = 200, seed: int = 0
                    ) -> list[JamAnalysis]:
    """One ``JamAnalysis`` per (D, mixture, Delta, protocol) found in a packing table."""
    out = []
    for (dim, mixture, delta, protocol), group in table.groupby(
            ["dim", "mixture", "delta", "protocol"], sort=True):
        out.append(JamAnalysis(
            int(dim), str(mixture), f"{dim}|{mixture}|{delta!r}|{protocol}",
            size_statistics(group),
            fit_finite_size(group, int(dim), "mean", n_bootstrap, seed),
            fit_finite_size(group, int(dim), "width", n_bootstrap, seed),
            LITERATURE.get((int(dim), str(mixture)))))
    return out


def plot_jamming(analysis: JamAnalysis, path: Path) -> list[Path]:
    """Two panels: <phi_J> against N^(-1/(nu D)) with the extrapolation, and the width
    against N; written as PNG and PDF (``path`` plus .png, .pdf). Returns the files."""
    from shearjam.analysis.plots import new_figure, save_figure

    stats = analysis.stats
    fig, (left, right) = new_figure(ncols=2, width=4.5, height=3.8)
    fit = analysis.mean_fit
    n = stats["n"].to_numpy(float)
    if fit.determined:
        omega = 1.0 / (fit.nu * analysis.dim)
        xs = n ** (-omega)
        left.set_xlabel(rf"$N^{{-1/(\nu D)}}$ (dimensionless; $\nu$ = {fit.nu:.2f})")
        grid = np.linspace(0.0, xs.max() * 1.05, 50)
        left.plot(grid, fit.value - fit.amplitude * grid, "-", color="C0",
                  label=r"$\phi_J(\infty) - a\,N^{-1/(\nu D)}$")
        left.errorbar([0.0], [fit.value], yerr=[fit.value_err], fmt="s", color="C3",
                      label=rf"$\phi_J(\infty)$ = {fit.value:.4f} $\pm$ {fit.value_err:.4f}")
    else:
        xs = n
        left.set_xscale("log")
        left.set_xlabel(r"number of particles $N$")
        left.set_title("extrapolation not determined", fontsize=9)
    left.errorbar(xs, stats["phi_j_mean"], yerr=stats["phi_j_sem"], fmt="o", color="C0",
                  label=r"$\langle\phi_J\rangle$ over packings")
    if analysis.literature is not None:
        value, _err, source = analysis.literature
        left.axhline(value, color="0.5", ls="--", lw=1, label=f"{value:g} ({source})")
    left.set_ylabel(r"$\phi_J$, volume fraction (dimensionless)")
    left.legend(fontsize=7)
    right.errorbar(n, stats["width"], yerr=stats["width_err"], fmt="o", color="C1",
                   label="width (std over packings)")
    wfit = analysis.width_fit
    if wfit.determined:
        grid = np.geomspace(n.min(), n.max(), 50)
        right.plot(grid, wfit.value * grid ** (-1.0 / (wfit.nu * analysis.dim)), "-",
                   color="C1", label=rf"$w_0 N^{{-1/(\nu D)}}$, $\nu$ = {wfit.nu:.2f} "
                                     rf"$\pm$ {wfit.nu_err:.2f}")
    right.set_xscale("log")
    right.set_yscale("log")
    # the sizes themselves as ticks: minor labels of a log axis overlap within a decade
    right.set_xticks(n, [str(int(v)) for v in n])
    right.tick_params(axis="x", which="minor", bottom=False, labelbottom=False)
    right.set_xlabel(r"number of particles $N$")
    right.set_ylabel(r"width of $\phi_J$ (dimensionless)")
    right.legend(fontsize=7)
    fig.suptitle(f"Jamming points, D = {analysis.dim}, mixture {analysis.mixture}", fontsize=10)
    return save_figure(fig, path.parent, path.name)
