"""Error budgets of the collapse exponents: value +- stat +- sys, the systematic part taken
from the choices a fit makes and the data do not fix.

The central fit is the joint collapse of T and S (``collapse.fit_collapse``: one phi_J, one
alpha, their |Phi| exponents) with phi_J held at an estimate made without the collapse (for
example the isotropic jamming point of ``shearjam jam``, or the paper's value). Each source of
systematic error is a variation of one choice, refitted:

- ``phi_J``: phi_J at the estimate plus and minus its error (the larger shift counts);
- ``rate window``: the fit window without its largest rate;
- ``Phi window``: without the points farthest from phi_J (|Phi| above ``phi_cut``);
- ``system size``: the larger system's rows in place of the smaller one's where both exist
  (at the same phi and rate);
- ``correction``: the fit with the leading correction to scaling (``fit_collapse``'s
  ``correction``) against the one without.

The statistical error is the larger of two bootstrap errors of the central fit: the
parametric one (noise of each point's error, scaled by the square root of the packings'
chi2/dof about their mean, ``error_scale``, from the seed campaigns: the blocking errors of
single runs are that much too small) and the one that resamples the points of each curve
(the data's own scatter about the collapse). The total is stat and every systematic shift
added in quadrature; a distance from the theory is quoted in units of the total. A variation
that cannot be fitted (too few points left, a parameter not determined) is named in
``missing``, and the total then says it is a lower bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from shearjam.analysis.collapse import fit_collapse
from shearjam.errors import ConfigError
from shearjam.jsonable import to_jsonable

#: the parameters a T + S budget reports
PARAMETERS = ("alpha", "x_phi", "y_phi", "x_gamma", "y_gamma")


@dataclass
class Budget:
    """The budget of one data set. phi_j: (value, error, where it comes from). values,
    stat: the central fit and its scaled bootstrap errors; systematics: source -> parameter
    -> |shift|; missing: source -> why it could not be evaluated; theory: the paper's
    exponents; n_points: rows of the central fit."""

    dim: int
    phi_j: tuple[float, float, str]
    values: dict[str, float]
    stat: dict[str, float]
    error_scale: float
    systematics: dict[str, dict[str, float]] = field(default_factory=dict)
    missing: dict[str, str] = field(default_factory=dict)
    theory: dict[str, float] = field(default_factory=dict)
    n_points: int = 0

    def systematic(self, name: str) -> float:
        """All systematic shifts of a parameter in quadrature."""
        return math.sqrt(sum(s.get(name, 0.0) ** 2 for s in self.systematics.values()))

    def total(self, name: str) -> float:
        return math.hypot(self.stat[name], self.systematic(name))

    def distance(self, name: str) -> float | None:
        """(value - theory) / total error."""
        if name not in self.theory or not self.total(name) > 0:
            return None
        return (self.values[name] - self.theory[name]) / self.total(name)

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for name in PARAMETERS:
            if name not in self.values:
                continue
            out.append({"parameter": name, "value": self.values[name], "stat": self.stat[name],
                        **{f"sys_{k}": v.get(name, math.nan)
                           for k, v in self.systematics.items()},
                        "sys": self.systematic(name), "total": self.total(name),
                        "theory": self.theory.get(name, math.nan),
                        "distance": self.distance(name)})
        return out

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"dim": self.dim, "phi_j": list(self.phi_j),
                            "error_scale": self.error_scale, "n_points": self.n_points,
                            "rows": self.rows(), "missing": self.missing})

    def markdown(self) -> str:
        """A table: value +- stat +- sys, each systematic source, the theory, the distance."""
        sources = list(self.systematics)
        head = ["exponent", "value ± stat ± sys", *sources, "theory", "distance"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows():
            dist = r["distance"]
            cells = [r["parameter"],
                     f"{r['value']:.3f} ± {r['stat']:.3f} ± {r['sys']:.3f}",
                     *(f"{r[f'sys_{s}']:.3f}" for s in sources),
                     f"{r['theory']:g}",
                     "n/a" if dist is None else f"{dist:+.1f} total"]
            lines.append("| " + " | ".join(cells) + " |")
        value, err, source = self.phi_j
        lines.append("")
        lines.append(f"φ_J = {value:.5f} ± {err:.5f} ({source}), held fixed; "
                     f"{self.n_points} points; statistical errors scaled by "
                     f"{self.error_scale:.2f} (the packings' scatter).")
        if self.missing:
            lines.append("Not evaluated, so the totals are lower bounds: " + "; ".join(
                f"{k} ({v})" for k, v in self.missing.items()) + ".")
        return "\n".join(lines)


def seed_error_scale(rows: pd.DataFrame, quantities: tuple[str, ...] = ("T", "S")) -> float:
    """sqrt of the pooled chi2/dof of the packings (seeds) about their weighted mean, over
    every (D, N, phi, rate) with two or more seeds and the quantities given; 1 where there
    are none or the scatter is within the errors. The factor by which single runs' blocking
    errors understate the packing-to-packing scatter."""
    chi2, dof = 0.0, 0
    for _key, group in rows.groupby(["dim", "n", "phi", "rate"]):
        if len(group) < 2:
            continue
        for q in quantities:
            x, e = group[q].to_numpy(float), group[f"{q}_err"].to_numpy(float)
            ok = np.isfinite(x) & (e > 0)
            if ok.sum() < 2:
                continue
            w = 1.0 / e[ok] ** 2
            mean = np.sum(w * x[ok]) / np.sum(w)
            chi2 += float(np.sum(w * (x[ok] - mean) ** 2))
            dof += int(ok.sum()) - 1
    return math.sqrt(max(1.0, chi2 / dof)) if dof else 1.0


def _fit(rows: pd.DataFrame, dim: int, phi_j: float, n_bootstrap: int, seed: int,
         correction: bool = False, bootstrap: str = "parametric"
         ) -> tuple[dict[str, float], dict[str, float]]:
    """Joint T + S collapse at fixed phi_J: (params, errors) of ``PARAMETERS``; raises
    ConfigError when the rows cannot be fitted or a parameter is not determined."""
    fit = fit_collapse(rows, ["T", "S"], dim, fix={"phi_J": phi_j}, n_bootstrap=n_bootstrap,
                       seed=seed, correction=correction, bootstrap=bootstrap)
    undetermined = set(getattr(fit, "undetermined", {}) or {}) & set(PARAMETERS)
    if undetermined:
        raise ConfigError(f"not determined: {', '.join(sorted(undetermined))}")
    return ({k: float(fit.params[k]) for k in PARAMETERS},
            {k: float(fit.errors[k]) for k in PARAMETERS})


def _larger_size(rows: pd.DataFrame) -> pd.DataFrame | None:
    """The rows with the largest N in place of the others at the same (phi, rate), or None
    when no state point has two sizes."""
    sizes = sorted(pd.unique(rows["n"]))
    if len(sizes) < 2:
        return None
    key = rows["phi"].round(8).astype(str) + "|" + rows["rate"].map("{:.6g}".format)
    big = rows["n"] == sizes[-1]
    replaced = key.isin(set(key[big]))
    if not (replaced & ~big).any():
        return None
    return rows[big | ~replaced]


def exponent_budget(rows: pd.DataFrame, dim: int, phi_j: tuple[float, float, str],
                    theory: dict[str, float], phi_cut: float = 0.02, error_scale: float = 1.0,
                    n_bootstrap: int = 50, seed: int = 0) -> Budget:
    """The budget of the joint T + S collapse of ``rows`` (one data set's fit window; where
    two system sizes exist the central fit uses the smaller one, and the larger one is a
    systematic variation). phi_j: (value, error, source). theory: the exponents to compare
    with. phi_cut: the |Phi| above which the ``Phi window`` variation drops points."""
    if not error_scale >= 1.0:
        raise ConfigError(f"error_scale must be >= 1 (the packings' scatter can only add to "
                          f"the blocking errors), got {error_scale!r}")
    value, err, _source = phi_j
    sizes = sorted(pd.unique(rows["n"]))
    base = rows[rows["n"] == sizes[0]]
    scaled = base.copy()
    for q in ("T", "S"):
        scaled[f"{q}_err"] = scaled[f"{q}_err"] * error_scale
    params, errors = _fit(scaled, dim, value, n_bootstrap, seed)
    if n_bootstrap > 1:  # and the data's own scatter about the collapse, if that is larger
        _, by_points = _fit(base, dim, value, n_bootstrap, seed, bootstrap="points")
        errors = {k: max(errors[k], by_points[k]) for k in errors}
    budget = Budget(dim, phi_j, params, errors, error_scale,
                    theory={k: float(v) for k, v in theory.items() if k in PARAMETERS},
                    n_points=len(base))

    def shift(name: str, variant: pd.DataFrame | None, at: float = value,
              why_none: str = "", correction: bool = False) -> dict[str, float] | None:
        if variant is None:
            budget.missing[name] = why_none
            return None
        try:
            p, _ = _fit(variant, dim, at, 0, seed, correction)
        except ConfigError as exc:
            budget.missing[name] = str(exc).split(";")[0]
            return None
        return {k: abs(p[k] - params[k]) for k in PARAMETERS}

    if err > 0:
        ups = [shift("phi_J", base, value + s * err) for s in (1, -1)]
        if all(u is not None for u in ups):
            budget.systematics["phi_J"] = {k: max(u[k] for u in ups) for k in PARAMETERS}
    else:
        budget.missing["phi_J"] = "its error is not known"
    top = base["rate"].max()
    lower = base[base["rate"] < top * (1 - 1e-9)]
    s = shift("rate window", lower if len(lower) else None, why_none="one rate only")
    if s:
        budget.systematics["rate window"] = s
    near = base[(base["phi"] - value).abs() <= phi_cut]
    s = shift("Phi window", near if len(near) < len(base) else None,
              why_none=f"no point beyond |Phi| = {phi_cut:g}")
    if s:
        budget.systematics["Phi window"] = s
    s = shift("system size", _larger_size(rows), why_none="one system size")
    if s:
        budget.systematics["system size"] = s
    s = shift("correction", base, correction=True)
    if s:
        budget.systematics["correction"] = s
    return budget


def phi_j_scan(rows: pd.DataFrame, dim: int, phi_values: np.ndarray, n_bootstrap: int = 20,
               seed: int = 0) -> pd.DataFrame:
    """The joint T + S exponents fitted at each phi_J of ``phi_values`` (one row each, with
    bootstrap errors and the collapse quality; NaN where the fit fails)."""
    out = []
    for phi in np.asarray(phi_values, float):
        row: dict[str, Any] = {"phi_J": float(phi)}
        try:
            fit = fit_collapse(rows, ["T", "S"], dim, fix={"phi_J": float(phi)},
                               n_bootstrap=n_bootstrap, seed=seed)
            for k in PARAMETERS:
                row[k], row[f"{k}_err"] = float(fit.params[k]), float(fit.errors[k])
            row["quality"] = float(fit.quality)
        except ConfigError as exc:
            row["error"] = str(exc)
        out.append(row)
    return pd.DataFrame(out)


def plot_phi_j_scan(scan: pd.DataFrame, theory: dict[str, float], path: Path,
                    marks: dict[str, tuple[float, float]] | None = None) -> list[Path]:
    """Each exponent against the phi_J it was fitted with, the theory as lines and the
    phi_J estimates of ``marks`` (label -> (value, error)) as bands; PNG and PDF."""
    from shearjam.analysis.plots import new_figure, save_figure, unit_label

    labels = {"alpha": r"$\alpha$", "x_phi": r"$x_\Phi$", "y_phi": r"$y_\Phi$",
              "x_gamma": r"$x_{\dot\gamma}$", "y_gamma": r"$y_{\dot\gamma}$"}
    fig, axes = new_figure(ncols=len(PARAMETERS), width=2.8, height=3.2)
    for ax, name in zip(axes, PARAMETERS, strict=True):
        if name in scan:
            ax.errorbar(scan["phi_J"], scan[name], yerr=scan[f"{name}_err"], fmt="o-", ms=3)
        if name in theory:
            ax.axhline(theory[name], color="k", lw=1, ls="--", label="theory")
        for k, (label, (v, e)) in enumerate((marks or {}).items()):
            ax.axvspan(v - e, v + e, color=f"C{k + 1}", alpha=0.25, label=label)
        ax.set_xlabel(unit_label(r"$\phi_J$ held fixed"))
        ax.set_ylabel(unit_label(labels[name]))
    axes[0].legend(fontsize=7)
    return save_figure(fig, path.parent, path.name)
