"""The validation report: the paper's tests applied to committed result tables, as one page.

``build_report(results, out)`` reads every ``*.csv`` summary table in ``results`` (one row
per finished state point, as ``validation/export.py`` writes them), splits the rows into data
sets of one dynamics, one contact exponent Delta, one mixture and one dimension, and for each
data set runs what its rows allow:

- Fig. 1 of the paper (collapse of T, S, omega at the paper's phi_J, exponents and
  amplitudes) in the paper's rate window and over all rates, with the collapse quality of the
  theory's values next to free fits (``fit_collapse``);
- the fit-window study: free-fit phi_J and exponents against the largest rate admitted to
  the fit, and against the largest |Phi| admitted, with bootstrap errors, next to the
  theory's and Hatano's exponents;
- the Bagnold coefficient S/rate^2 below phi_J: beta free, beta fixed at the theory's, and
  with a correction-to-scaling term (``fit_bagnold_corrected``); the effective exponent
  between neighbouring points, and beta against the largest |Phi| admitted
  (``bagnold_distance_window``);
- the amplitudes of T, S and omega at phi_J against the paper's;
- for overdamped data (Olsson & Teitel's model): the Newtonian viscosity S/rate, phi_J and
  beta against the literature.

It writes ``report.md`` (a Markdown page: every number and figure names the rows it used),
``report.json`` (every number), ``fit_window.csv`` and the figures (PNG) into ``out``.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from shearjam import model
from shearjam._files import atomic_write, atomic_write_text
from shearjam._version import __version__
from shearjam.analysis import plots
from shearjam.analysis.claims import _data_set_label as _headline_label
from shearjam.analysis.claims import claims_job, headline
from shearjam.analysis.collapse import (
    MODELS,
    OVERLAP_LIMIT_NOTE,
    PHI_EXPONENT,
    PLATEAU_MAX_REL_ERR,
    PLATEAU_RTOL,
    RATE_EXPONENT,
    InsufficientDataError,
    ModelFit,
    _fit_model,
    collapse_quality,
    fit_collapse,
    fit_omega_envelope,
    fit_viscosity,
    not_determined,
    required_overlap,
)
from shearjam.analysis.fits import clean_table, load_table
from shearjam.analysis.limits import PAPER_PHI_C, fig2b
from shearjam.analysis.theory import (
    PAPER_AMPLITUDES,
    PHI_J,
    THEORY_CLASS,
    derived_exponents,
    exponents,
    scale,
)
from shearjam.errors import ConfigError
from shearjam.jsonable import to_jsonable

#: The paper's shear-rate window per dimension (its Figs. 1-3).
PAPER_WINDOW: dict[int, tuple[float, float]] = {2: (5e-7, 5e-5), 3: (5e-7, 5e-5),
                                                4: (5e-6, 5e-4)}
#: Hatano's exponents (3D linear springs, rates above ~1e-4), as the paper quotes them.
HATANO = {"x_phi": 2.5, "x_gamma": 1.3, "y_phi": 1.2, "y_gamma": 0.57}


def hatano_for(delta: float) -> dict[str, float]:
    """Hatano's exponents where they apply (linear springs, Delta = 1), else none."""
    return dict(HATANO) if delta == 1.0 else {}
#: Vagberg, Olsson & Teitel, PRE 93, 052902 (2016): Bagnold beta with a correction term.
BETA_VOT = (5.0, 0.4)
#: Olsson & Teitel, PRL 99, 178001 (2007) and the same group's later estimates (overdamped).
OT_PHI_J_2007 = 0.8415
OT_PHI_J_LATER = (0.8433, 0.8435)
OT_BETA_LATER = (2.6, 2.8)
#: exponent of the correction-to-scaling term of ``fit_bagnold_corrected``
CORRECTION_OMEGA = 1.0
#: the near-phi_J Bagnold fit admits points up to this |Phi|: in 3D and 4D the effective
#: exponent is 3.9-6.6 within it and 3.1-3.7 beyond it (docs/validation.md)
BAGNOLD_NEAR = 0.02
#: rows within this |Phi| of the paper's phi_J count as "at phi_J" for the amplitudes
AT_PHI_J = 1e-4
#: the contact-law key of frictionless rows
FRICTIONLESS = "frictionless"
#: flow exponent d ln S / d ln rate at which the frictional phi_J estimate is read (the
#: paper's critical y_gamma = 2/5 for linear springs)
FLOW_CROSSING = 0.4
#: fewest volume fractions on each side of phi_J with which a collapse fit can locate it
MIN_PHIS_PER_SIDE = 3
#: 2D literature range of phi_J for friction coefficients of order one
PHI_J_FRICTION_2D = (0.77, 0.80)


def _corrected_power(phi: np.ndarray, p: dict[str, float]) -> np.ndarray:
    x = np.abs(p["phi_J"] - phi)
    return p["B"] * x ** (-p["beta"]) * (1.0 + p["c"] * x ** p["omega"])


MODELS["power_corrected"] = (_corrected_power,
                             "B |phi_J - phi|^-beta (1 + c |phi_J - phi|^omega)")


def _bagnold_arrays(points: pd.DataFrame, phi_j: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """phi, value, relative error of Bagnold points, and the start value of B for beta = 4."""
    phi, y = points["phi"].to_numpy(float), points["value"].to_numpy(float)
    return phi, y, points["err"].to_numpy(float) / y, float(np.median(y * (phi_j - phi) ** 4.0))


def fit_bagnold_corrected(points: pd.DataFrame, phi_j: float,
                          omega: float = CORRECTION_OMEGA) -> ModelFit:
    """B |Phi|^-beta (1 + c |Phi|^omega) fitted to Bagnold points (columns phi, value, err, as
    ``ViscosityFit.points``) with phi_J fixed (too few points to free it as well) and omega
    fixed; B, beta and c free. Needs 4 points."""
    if len(points) < 4:
        raise InsufficientDataError(
            f"the corrected Bagnold fit needs >= 4 points below phi_J; found {len(points)}")
    phi, y, dlog, b0 = _bagnold_arrays(points, phi_j)
    xmax = float(np.max(phi_j - phi))
    return _fit_model("power_corrected", phi, y, dlog,
                      {"B": b0, "beta": 4.0, "c": 0.0, "phi_J": phi_j, "omega": omega},
                      {"phi_J": phi_j, "omega": omega},
                      {"beta": (0.0, 50.0), "c": (-0.999 / xmax**omega, 1e6)}, {"beta": 4.0})


def fit_bagnold_fixed_phi_j(points: pd.DataFrame, phi_j: float) -> ModelFit:
    """B |Phi|^-beta fitted to Bagnold points (columns as ``ViscosityFit.points``) with phi_J
    fixed at ``phi_j``: the partner of ``fit_bagnold_corrected`` without the correction, so
    that the two differ by the correction alone. Needs 3 points."""
    if len(points) < 3:
        raise InsufficientDataError(
            f"the Bagnold fit with phi_J fixed needs >= 3 points below phi_J; found "
            f"{len(points)}")
    phi, y, dlog, b0 = _bagnold_arrays(points, phi_j)
    return _fit_model("power", phi, y, dlog, {"B": b0, "beta": 4.0, "phi_J": phi_j},
                      {"phi_J": phi_j}, {"beta": (0.0, 50.0)}, {"beta": 4.0})


def local_bagnold_exponents(points: pd.DataFrame, phi_j: float) -> pd.DataFrame:
    """The effective exponent between neighbouring Bagnold points (columns as
    ``ViscosityFit.points``): beta_eff = -d ln(S/rate^2) / d ln|Phi| with Phi = phi - phi_j,
    its error from the two points' errors, at the geometric mean of their |Phi|. An
    exponent that grows towards phi_J is what a correction to scaling does. Columns
    abs_phi_lo, abs_phi_hi, abs_phi (the mean), beta, err."""
    p = points[points["phi"] < phi_j].sort_values("phi", ascending=False)
    x = (phi_j - p["phi"]).to_numpy(float)
    y, e = p["value"].to_numpy(float), p["err"].to_numpy(float)
    dlnx = np.log(x[1:] / x[:-1])
    beta = -np.log(y[1:] / y[:-1]) / dlnx
    err = np.hypot(e[1:] / y[1:], e[:-1] / y[:-1]) / dlnx
    return pd.DataFrame({"abs_phi_lo": x[:-1], "abs_phi_hi": x[1:],
                         "abs_phi": np.sqrt(x[1:] * x[:-1]), "beta": beta, "err": err})


def bagnold_distance_window(points: pd.DataFrame, phi_j: float) -> pd.DataFrame:
    """``fit_bagnold_fixed_phi_j`` on the points nearest phi_J: one fit for each largest
    |Phi| admitted, from the three nearest points (the fewest it takes) to all of them. A
    beta that changes as far points join is a correction to scaling (or a Bagnold regime
    that has ended). Points as ``ViscosityFit.points``. Columns abs_phi_max, n, beta, err,
    chi2_dof; empty with fewer than 3 points below phi_J."""
    p = points[points["phi"] < phi_j].sort_values("phi", ascending=False)
    rows = []
    for n in range(3, len(p) + 1):
        fit = fit_bagnold_fixed_phi_j(p.iloc[:n], phi_j)
        rows.append({"abs_phi_max": float(phi_j - p["phi"].iloc[n - 1]), "n": n,
                     "beta": fit.params["beta"], "err": fit.errors.get("beta", math.nan),
                     "chi2_dof": fit.chi2_per_dof})
    return pd.DataFrame(rows, columns=["abs_phi_max", "n", "beta", "err", "chi2_dof"])


def _distance_window_lines(points: pd.DataFrame, phi_j: float) -> list[str]:
    window = bagnold_distance_window(points, phi_j)
    if window.empty:
        return []
    return ["β with the paper's φ_J fitted to the points nearest φ_J, against the largest "
            "|Φ| admitted (a β that moves as far points join says the far ones are not yet, "
            "or no longer, in the scaling regime):", "",
            "| largest \\|Φ\\| | points | β | χ²/dof |", "|---|---|---|---|",
            *(f"| {r.abs_phi_max:.4g} | {r.n} | {_pm(r.beta, r.err)} | "
              f"{r.chi2_dof:.2g} |" for r in window.itertuples()), ""]


def _local_beta_lines(points: pd.DataFrame, phi_j: float) -> list[str]:
    local = local_bagnold_exponents(points, phi_j)
    if local.empty:
        return []
    return ["The effective exponent between neighbouring points, −Δ ln(S/γ̇²)/Δ ln|Φ| with "
            "the paper's φ_J (a correction to scaling makes it change with |Φ|):", "",
            "| \\|Φ\\| from | to | β_eff |", "|---|---|---|",
            *(f"| {r.abs_phi_lo:.4g} | {r.abs_phi_hi:.4g} | {_pm(r.beta, r.err)} |"
              for r in local.itertuples()), ""]


# --- data sets -----------------------------------------------------------------------------------

@dataclass
class DataSet:
    """The rows of one dynamics, Delta, mixture and dimension, and where they came from."""

    dynamics: str
    delta: float
    mixture: str
    dim: int
    rows: pd.DataFrame
    #: "frictionless", or "mu<value>" for the frictional law with that coefficient
    law: str = FRICTIONLESS

    @property
    def key(self) -> str:
        """A file-name-safe name, e.g. ``inertial-delta1-D2-paper``."""
        mix = ("paper" if self.is_paper_mixture
               else "mix" + "_".join(re.findall(r"[0-9.]+", self.mixture)))
        law = "" if self.law == FRICTIONLESS else f"-{self.law}"
        return f"{self.dynamics}-delta{self.delta:g}-D{self.dim}-{mix}{law}"

    @property
    def title(self) -> str:
        """The data set in words, for headings: 'D = 2, Δ = 1, inertial, the paper's mixture'."""
        mix = "the paper's mixture" if self.is_paper_mixture else f"diameters {self.mixture}"
        law = "" if self.law == FRICTIONLESS else f", frictional μ = {self.law[2:]}"
        return f"D = {self.dim}, Δ = {self.delta:g}, {self.dynamics}, {mix}{law}"

    @property
    def is_paper_mixture(self) -> bool:
        return self.mixture == "[0.7, 0.8, 0.9, 1.0]"

    @property
    def paper_model(self) -> bool:
        """The paper's model: inertial, its mixture (its phi_J holds only for that)."""
        return (THEORY_CLASS[self.dynamics] == "inertial" and self.is_paper_mixture
                and self.dim in PHI_J and self.law == FRICTIONLESS)

    def provenance(self, rows: pd.DataFrame | None = None) -> str:
        """Which rows: count, campaigns, N, rates, phis, versions (of the engine, and of the
        estimator where the errors were recomputed: column ``errors_by``)."""
        r = self.rows if rows is None else rows
        if len(r) == 0:
            return "no rows"
        camps = ", ".join(_short_table_names(pd.unique(r["campaign"])))
        ns = ", ".join(str(int(n)) for n in sorted(pd.unique(r["n"])))
        vers = _versions(pd.unique(r["version"])) if "version" in r else "unknown"
        by = _errors_by(r)
        errors = f" ({by})" if by else ""
        return (f"{len(r)} rows of {camps}; N = {ns}; rates {r['rate'].min():.3g} .. "
                f"{r['rate'].max():.3g} ({r['rate'].nunique()} values); {r['phi'].nunique()} "
                f"phi in {r['phi'].min():.5g} .. {r['phi'].max():.5g}; shearjam {vers}"
                f"{errors}")


def load_results(results: str | Path) -> pd.DataFrame:
    """Every ``*.csv`` table in the folder ``results``, one frame, with a ``campaign`` column
    (the file stem). A folder without tables is a ConfigError."""
    folder = Path(results)
    if not folder.is_dir():
        raise ConfigError(f"results folder {folder} does not exist")
    files = sorted(folder.glob("*.csv"))
    if not files:
        raise ConfigError(f"results folder {folder} holds no .csv tables")
    frames = []
    for f in files:
        df = load_table(f)
        if len(df):
            frames.append(clean_table(df, source=str(f)).assign(campaign=f.stem))
    if not frames:
        raise ConfigError(f"the tables in {folder} have no rows")
    return pd.concat(frames, ignore_index=True)


def _law_keys(df: pd.DataFrame) -> pd.Series:
    if "contact_law" not in df:
        return pd.Series(FRICTIONLESS, index=df.index)
    # Cundall-Strack with the spring-alone rule keeps the key "mu<m>" of earlier reports;
    # the other frictional laws and rules are other models, so other data sets
    law = df["contact_law"].fillna("power_law").astype(str)
    rule = (df["slide_rule"].fillna("spring").astype(str) if "slide_rule" in df
            else pd.Series("spring", index=df.index))
    mu = df["mu"] if "mu" in df else pd.Series(np.nan, index=df.index)
    keys = []
    for name, r, m in zip(law, rule, mu, strict=True):
        if name not in model.LAWS or not model.has_rotations(name):
            keys.append(FRICTIONLESS)
            continue
        prefix = "" if name == "frictional" else f"{name}-"
        keys.append(f"{prefix}mu{m:g}" + ("" if r == "spring" else f"-{r}"))
    return pd.Series(keys, index=df.index)


def split_datasets(df: pd.DataFrame) -> list[DataSet]:
    """The rows grouped by dynamics, Delta, mixture (diameters), dimension and contact law
    (frictionless, or frictional with one friction coefficient)."""
    df = df.copy()
    df["dynamics"] = df["dynamics"].fillna("inertial") if "dynamics" in df else "inertial"
    df["delta"] = df["delta"].fillna(1.0) if "delta" in df else 1.0
    df["diameters"] = df["diameters"].astype(str) if "diameters" in df else "[0.7, 0.8, 0.9, 1.0]"
    df["_law"] = _law_keys(df)
    sets = []
    for (dyn, delta, mix, dim, law), rows in df.groupby(
            ["dynamics", "delta", "diameters", "dim", "_law"]):
        sets.append(DataSet(str(dyn), float(delta), str(mix), int(dim),
                            rows.drop(columns="_law").reset_index(drop=True), str(law)))
    return sets


# --- the analyses --------------------------------------------------------------------------------

def _window(rows: pd.DataFrame, dim: int) -> pd.DataFrame:
    lo, hi = PAPER_WINDOW[dim]
    return rows[(rows["rate"] >= lo * (1 - 1e-9)) & (rows["rate"] <= hi * (1 + 1e-9))]


def _try(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, str | None]:
    try:
        return fn(*args, **kwargs), None
    except (InsufficientDataError, ConfigError) as exc:
        return None, str(exc)


def collapse_table(ds: DataSet, n_bootstrap: int, seed: int) -> list[dict[str, Any]]:
    """Theory collapse quality and free fit, for T, S, omega, in the paper window and over
    all rates. One dict per (window, quantity)."""
    out = []
    for label, rows in (("paper window", _window(ds.rows, ds.dim)), ("all rates", ds.rows)):
        for q in ("T", "S", "omega"):
            entry: dict[str, Any] = {"window": label, "quantity": q, "rows": len(rows)}
            th, why = _try(collapse_quality, rows, q, ds.dim)
            entry["quality_theory"] = th.quality if th is not None else math.nan
            fit, why_fit = _try(fit_collapse, rows, q, ds.dim, n_bootstrap=n_bootstrap,
                                seed=seed)
            if fit is None:
                entry["skipped"] = why_fit or why
            else:
                entry.update(fit=fit.params, errors=fit.errors, quality_fit=fit.quality,
                             n_points=fit.n_points, at_overlap_limit=fit.at_overlap_limit,
                             undetermined=fit.undetermined)
            out.append(entry)
    return out


def fit_window_study(rows: pd.DataFrame, dim: int, quantities: Sequence[str] = ("T", "S"),
                     n_bootstrap: int = 20, seed: int = 0, min_rates: int = 3,
                     min_phis_per_side: int = MIN_PHIS_PER_SIDE,
                     phi_limits: Sequence[float] = (0.005, 0.01, 0.02, 0.03),
                     phi_floors: Sequence[float] = (0.002, 0.005)) -> pd.DataFrame:
    """Free collapse fits on nested windows of the data.

    'rate_max': rows with rate <= each data rate (from the min_rates-th lowest up);
    'phi_max': rows with |phi - paper phi_J| <= each of phi_limits;
    'phi_min': rows of the paper's rate window with |phi - paper phi_J| >= each of
    phi_floors (the points nearest phi_J left out: there a small system's own jamming
    density, which fluctuates from packing to packing, matters most). One row per (window kind,
    limit, quantity) with the fitted phi_J, alpha, |Phi| and rate exponents, their bootstrap
    errors, the fit's chi2/dof and the theory's collapse quality on the same rows. Windows
    with too few points, or with fewer than min_phis_per_side volume fractions on either side
    of the paper's phi_J (phi_J cannot be located between two curves: the fit puts it next
    to one of them and the exponents follow), are left out. A window that cannot test the
    collapse keeps its row, with the reason in column ``skipped`` (empty for a fit) and no
    parameters: where the fit cannot be made, and where the theory's values (the paper's
    phi_J) overlap fewer points than a fitted collapse needs (``required_overlap``): its rates
    span too little for the curves to meet there, so a free fit could only find parameters
    far from the paper's, chosen by the overlap it needs rather than by the data.
    ``n_overlap`` and ``n_overlap_theory`` count the points on which the fit's and the
    theory's qualities are measured; ``at_overlap_limit`` marks a fit set by the overlap it
    needs (``CollapseFit.at_overlap_limit``).
    """
    phi_j = PHI_J[dim]
    rates = np.sort(pd.unique(rows["rate"]))
    windows: list[tuple[str, float, pd.DataFrame]] = [
        ("rate_max", float(r), rows[rows["rate"] <= r * (1 + 1e-9)])
        for r in rates[max(min_rates - 1, 0):]]
    windows += [("phi_max", float(p), rows[np.abs(rows["phi"] - phi_j) <= p + 1e-12])
                for p in phi_limits]
    in_window = _window(rows, dim)
    windows += [("phi_min", float(p),
                 in_window[np.abs(in_window["phi"] - phi_j) >= p * (1 - 1e-9)])
                for p in phi_floors]
    out = []
    seen: set[tuple[str, frozenset]] = set()
    for kind, limit, sub in windows:
        rows_of_window = (kind, frozenset(sub.index))
        if rows_of_window in seen:  # no point of the grid between this limit and the last
            continue
        seen.add(rows_of_window)
        phis = pd.unique(sub["phi"]) - phi_j
        if min((phis < -AT_PHI_J).sum(), (phis > AT_PHI_J).sum()) < min_phis_per_side:
            continue
        for q in quantities:
            row = {"window": kind, "limit": limit, "quantity": q, "rows": len(sub),
                   **_free_fit_row(sub, q, dim, n_bootstrap, seed)}
            row["fit_failed"] = not row["skipped"] and _fit_failed(row)
            out.append(row)
    return _free_fit_frame(out, quantities)


def _free_fit_frame(rows: list[dict[str, Any]], quantities: Sequence[str]) -> pd.DataFrame:
    """Rows of ``_free_fit_row`` as a table whose fit columns exist even where every fit was
    skipped (NaN there; at_overlap_limit False)."""
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    params = ["phi_J", "alpha", *(e[q] for q in quantities for e in (PHI_EXPONENT, RATE_EXPONENT))]
    for column in ("quality", "n_overlap", *params, *(f"{n}_err" for n in params)):
        if column not in table:
            table[column] = math.nan
    limited = table.get("at_overlap_limit", pd.Series(False, index=table.index))
    table["at_overlap_limit"] = limited.astype("boolean").fillna(False).astype(bool)
    table["undetermined"] = table.get("undetermined", pd.Series("", index=table.index)
                                      ).fillna("")
    return table


def _free_fit_row(rows: pd.DataFrame, quantity: str, dim: int, n_bootstrap: int,
                  seed: int) -> dict[str, Any]:
    """The theory's collapse quality of the rows and a free ``fit_collapse`` of them, as the
    columns of ``fit_window_study``: no fit (``skipped`` gives why) where the theory's values
    overlap too few points to compare with one (``_too_little_overlap``)."""
    th, _ = _try(collapse_quality, rows, quantity, dim)
    fit, why = None, _too_little_overlap(th)
    if why is None:
        fit, why = _try(fit_collapse, rows, quantity, dim, n_bootstrap=n_bootstrap, seed=seed)
    row: dict[str, Any] = {
        "n_points": th.n_points if th is not None else len(rows),
        "quality_theory": th.quality if th is not None else math.nan,
        "n_overlap_theory": th.n_overlap if th is not None else 0, "skipped": why or ""}
    if fit is not None:
        row.update(quality=fit.quality, n_overlap=fit.n_overlap,
                   at_overlap_limit=fit.at_overlap_limit,
                   undetermined=_why_text(fit.undetermined))
        for name, value in fit.params.items():
            row[name], row[f"{name}_err"] = value, fit.errors.get(name, math.nan)
    return row


def _too_little_overlap(th: Any) -> str | None:
    """Why the theory's collapse of a window cannot be compared with a fit (None: it can)."""
    if th is None:
        return None  # fit_collapse gives the reason
    need = required_overlap(th.n_points)
    if th.n_overlap >= need:
        return None
    return (f"at the paper's φ_J and exponents only {th.n_overlap} of {th.n_points} points "
            f"overlap another curve (a fitted collapse needs {need}): its curves are too short "
            "in rate for their spacing in |Φ|")


def _fit_failed(row: Mapping[str, Any]) -> bool:
    """A free collapse fit that collapses its rows worse than the theory's values (column
    ``fit_failed`` of ``fit_window_study``): the optimum was not found, so its parameters
    mean nothing."""
    return bool(row["quality"] > row["quality_theory"])


def amplitudes_at_phi_j(ds: DataSet) -> list[dict[str, Any]]:
    """T / rate^x_gamma, S / rate^y_gamma, omega / rate^z_gamma at phi = phi_J (paper's),
    per row (rate, seed) in the paper window, against A t_D^x_gamma etc. of the paper's
    amplitudes (the critical branch of a scaling function normalised to x^x_gamma as
    x -> infinity)."""
    exps = exponents(ds.delta)
    amp = PAPER_AMPLITUDES[ds.dim]
    at = _window(ds.rows, ds.dim)
    at = at[np.abs(at["phi"] - PHI_J[ds.dim]) < AT_PHI_J]
    at = at.sort_values(["rate", "seed"] if "seed" in at else "rate")
    out = []
    for q in (q for q in ("T", "S", "omega") if q in at):  # a table may lack a quantity
        _, b = exps.of(q)
        c, A = amp.of(q)
        paper = A * c**b
        for _, r in at.iterrows():
            value = r[q] / r["rate"] ** b
            err = r.get(f"{q}_err", math.nan) / r["rate"] ** b
            out.append({"quantity": q, "rate": float(r["rate"]),
                        "seed": int(r["seed"]) if "seed" in r else 0, "value": float(value),
                        "err": float(err), "paper": paper, "ratio": float(value / paper)})
    return out


def rate_exponents_at_phi_j(ds: DataSet) -> list[dict[str, Any]]:
    """The rate exponents x_gamma, y_gamma, z_gamma measured directly at phi = phi_J (paper's)
    in the paper window: weighted straight-line fits of log X against log rate (needs 3
    rates), with the standard error of the slope (scaled by sqrt(chi2/dof) where above 1)."""
    exps = exponents(ds.delta)
    at = _window(ds.rows, ds.dim)
    at = at[np.abs(at["phi"] - PHI_J[ds.dim]) < AT_PHI_J]
    out = []
    if at["rate"].nunique() < 3:
        return out
    hat = hatano_for(ds.delta)
    hatano = {"T": hat.get("x_gamma"), "S": hat.get("y_gamma"), "omega": None}
    for q in ("T", "S", "omega"):
        g = at[(at[q] > 0) & np.isfinite(at[f"{q}_err"])]
        x, y = np.log(g["rate"].to_numpy(float)), np.log(g[q].to_numpy(float))
        w = g[q].to_numpy(float) / g[f"{q}_err"].to_numpy(float)  # 1 / error of log X
        coef, cov = np.polyfit(x, y, 1, w=w, cov="unscaled")
        chi2 = float(np.sum((w * (y - np.polyval(coef, x))) ** 2))
        dof = len(x) - 2
        err = math.sqrt(cov[0, 0] * max(1.0, chi2 / dof if dof > 0 else 1.0))
        out.append({"quantity": q, "exponent": float(coef[0]), "err": err,
                    "theory": exps.of(q)[1], "hatano": hatano[q],
                    "n_rates": int(g["rate"].nunique()), "n_rows": len(x),
                    "chi2_per_dof": chi2 / dof if dof > 0 else math.nan})
    return out


def _per_size(ds: DataSet, analysis: Callable[[DataSet], list[dict[str, Any]]]
              ) -> dict[int, list[dict[str, Any]]]:
    """``analysis`` of the rows of each system size on its own; sizes it gives nothing for
    are left out."""
    out = {}
    for n in sorted(int(n) for n in pd.unique(ds.rows["n"])):
        result = analysis(replace(ds, rows=ds.rows[ds.rows["n"] == n]))
        if result:
            out[n] = result
    return out


def amplitudes_by_size(ds: DataSet) -> dict[int, list[dict[str, Any]]]:
    """``amplitudes_at_phi_j`` for each system size of the rows on its own; sizes without
    rows at phi_J in the paper window are left out."""
    return _per_size(ds, amplitudes_at_phi_j)


def rate_exponents_by_size(ds: DataSet) -> dict[int, list[dict[str, Any]]]:
    """``rate_exponents_at_phi_j`` for each system size of the rows on its own; sizes with
    fewer than 3 rates at phi_J in the paper window are left out."""
    return _per_size(ds, rate_exponents_at_phi_j)


#: the quantities the finite-size check compares
FINITE_SIZE_QUANTITIES = ("T", "S", "P", "Z", "omega")


def reference_n(rows: pd.DataFrame) -> int:
    """The system size with the most rows (the smallest of a tie): the one the collapse fits
    use; the other sizes are compared with it point by point."""
    counts = rows["n"].astype(int).value_counts()
    return int(min(counts.index[counts == counts.max()]))


def _measured(rows: pd.DataFrame, quantities: Sequence[str]) -> list[str]:
    """The quantities the rows have, with errors, and not all missing."""
    return [q for q in quantities if q in rows and f"{q}_err" in rows and rows[q].notna().any()]


def _point_means(rows: pd.DataFrame, quantities: Sequence[str]) -> pd.DataFrame:
    """One row per (n, phi, rate): the mean over its seeds, the error of that mean from the
    seeds' errors (independent runs), and how many seeds it has."""
    r = rows.assign(_phi=rows["phi"].round(9))
    agg: dict[str, Any] = {"seeds": ("phi", "size")}
    for q in quantities:
        agg[q] = (q, "mean")
        agg[f"{q}_err"] = (f"{q}_err", lambda e: float(np.sqrt(np.sum(e**2))) / len(e))
    out = r.groupby(["n", "_phi", "rate"]).agg(**agg).reset_index()
    return out.rename(columns={"_phi": "phi"})


def finite_size_table(rows: pd.DataFrame, ref_n: int | None = None,
                      quantities: Sequence[str] = FINITE_SIZE_QUANTITIES) -> pd.DataFrame:
    """Every point (phi, rate) measured at a size N other than ``ref_n`` (default
    ``reference_n``) next to the same point at ``ref_n``: the values, X_N / X_ref with its
    error, and z = (X_N - X_ref) / (combined error). Seeds of one point are averaged first.
    Empty when no other size shares a point with ``ref_n``."""
    ref_n = reference_n(rows) if ref_n is None else int(ref_n)
    qs = _measured(rows, quantities)
    means = _point_means(rows, qs)
    ref = means[means["n"] == ref_n].drop(columns="n")
    other = means[means["n"] != ref_n]
    pairs = other.merge(ref, on=["phi", "rate"], suffixes=("", "_ref"))
    out = pairs[["n", "phi", "rate", "seeds", "seeds_ref"]].assign(n_ref=ref_n)
    for q in qs:
        x, e = pairs[q].to_numpy(float), pairs[f"{q}_err"].to_numpy(float)
        xr, er = pairs[f"{q}_ref"].to_numpy(float), pairs[f"{q}_err_ref"].to_numpy(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = x / xr
            out[q], out[f"{q}_err"], out[f"{q}_ref"], out[f"{q}_ref_err"] = x, e, xr, er
            out[f"{q}_ratio"] = ratio
            out[f"{q}_ratio_err"] = np.abs(ratio) * np.hypot(e / x, er / xr)
            out[f"{q}_z"] = (x - xr) / np.hypot(e, er)
    return out.sort_values(["n", "phi", "rate"]).reset_index(drop=True)


def collapse_by_size(ds: DataSet, ref_n: int | None = None,
                     quantities: Sequence[str] = ("T", "S"), n_bootstrap: int = 20,
                     seed: int = 0) -> pd.DataFrame:
    """Free collapse fits (``fit_collapse``) of each size on the points (phi, rate) it shares
    with ``ref_n`` (seeds averaged), and of ``ref_n`` on the same points: whether the fitted
    phi_J and exponents depend on N. One row per (n, quantity) with the fit's parameters,
    errors, qualities and overlap counts as in ``fit_window_study`` (and skipped by its rule),
    ``points`` (shared points) and ``vs`` (the other size of the pair); ``skipped`` says why a
    fit was not made.
    Empty when no other size shares a point with ``ref_n``."""
    ref_n = reference_n(ds.rows) if ref_n is None else int(ref_n)
    means = _point_means(ds.rows, _measured(ds.rows, quantities)).assign(
        dim=ds.dim, delta=ds.delta, dynamics=ds.dynamics)
    key = ["phi", "rate"]
    ref = means[means["n"] == ref_n]
    out = []
    for n in sorted(int(n) for n in pd.unique(means["n"]) if int(n) != ref_n):
        other = means[means["n"] == n]
        shared = other[key].merge(ref[key])
        if shared.empty:
            continue
        for size, rows in ((n, other), (ref_n, ref)):
            rows = rows.merge(shared)
            out += [{"n": size, "vs": ref_n if size == n else n, "quantity": q,
                     "points": len(rows), "phis": int(rows["phi"].nunique()),
                     **_free_fit_row(rows, q, ds.dim, n_bootstrap, seed)} for q in quantities]
    return _free_fit_frame(out, quantities)


def seed_scatter_table(rows: pd.DataFrame,
                       quantities: Sequence[str] = FINITE_SIZE_QUANTITIES) -> pd.DataFrame:
    """Every point (n, phi, rate) run from two or more packings (seeds): per quantity, the
    chi^2 per degree of freedom of the seeds about their weighted mean with their blocking
    errors (about 1 where those errors are honest, large where they are too small), and the
    scatter of the seeds (standard deviation) over their median blocking error. Columns n,
    phi, rate, seeds, then <q>_chi2_dof and <q>_scatter_ratio for each quantity."""
    qs = _measured(rows, quantities)
    r = rows.assign(_phi=rows["phi"].round(9))
    out = []
    for (n, phi, rate), g in r.groupby(["n", "_phi", "rate"]):
        if len(g) < 2:
            continue
        row: dict[str, Any] = {"n": int(n), "phi": float(phi), "rate": float(rate),
                               "seeds": len(g)}
        for q in qs:
            x, e = g[q].to_numpy(float), g[f"{q}_err"].to_numpy(float)
            ok = np.isfinite(x) & np.isfinite(e) & (e > 0)
            x, e = x[ok], e[ok]
            if len(x) < 2:
                row[f"{q}_chi2_dof"] = row[f"{q}_scatter_ratio"] = math.nan
                continue
            w = 1.0 / e**2
            mean = np.sum(w * x) / np.sum(w)
            row[f"{q}_chi2_dof"] = float(np.sum(w * (x - mean) ** 2) / (len(x) - 1))
            row[f"{q}_scatter_ratio"] = float(np.std(x, ddof=1) / np.median(e))
        out.append(row)
    return pd.DataFrame(out)


#: |halves z| beyond which a row counts as drifting in the stationarity summary
DRIFT_Z = 3.0
STATIONARITY_QUANTITIES = ("T", "S", "P", "Z")


def stationarity_table(rows: pd.DataFrame,
                       quantities: Sequence[str] = STATIONARITY_QUANTITIES) -> pd.DataFrame:
    """The halves test of the rows (columns ``<q>_halves_z``: the second half of each measured
    window against the first, in their blocking errors), per quantity: rows tested, the rms
    of z (about 1 for stationary series with honest errors), the rows with |z| > DRIFT_Z
    and how many of them a normal z would give (two-sided tail). Empty when the tables have
    no such columns."""
    tail = math.erfc(DRIFT_Z / math.sqrt(2.0))  # P(|z| > DRIFT_Z) for a normal z
    out = []
    for q in quantities:
        col = f"{q}_halves_z"
        if col not in rows:
            continue
        z = rows[col].to_numpy(float)
        z = z[np.isfinite(z)]
        if not len(z):
            continue
        out.append({"quantity": q, "rows": len(z), "rms_z": float(np.sqrt(np.mean(z**2))),
                    "drifting": int((np.abs(z) > DRIFT_Z).sum()),
                    "expected": len(z) * tail})
    return pd.DataFrame(out)


#: shared volume fractions a rate needs for its own curve of X_N / X_ref against Phi
FINITE_SIZE_MIN_PHIS = 4


def _rates_across_phi(table: pd.DataFrame) -> list[tuple[int, float]]:
    """The (N, rate) pairs of the finite-size table with at least FINITE_SIZE_MIN_PHIS phi."""
    counts = table.groupby(["n", "rate"])["phi"].nunique()
    return [(int(n), float(r)) for (n, r), c in counts.items() if c >= FINITE_SIZE_MIN_PHIS]


def _size_ratio_title(quantity: str, n_ref: int) -> str:
    """'$T(N)/T(N = 1000)$', typeset like the axes."""
    symbol = plots.quantity_symbol(quantity)
    return f"${symbol}(N)/{symbol}(N = {n_ref})$"


def finite_size_figure(table: pd.DataFrame, phi_j: float) -> Any:
    """X_N / X_ref against the rate, one panel per quantity, one marker per phi (labelled
    by Phi = phi - phi_J) and size. A phi measured at one rate only is left to
    ``finite_size_phi_figure`` when that rate has a curve there."""
    qs = [q for q in FINITE_SIZE_QUANTITIES if f"{q}_ratio" in table]
    across = set(_rates_across_phi(table))
    fig, axes = plots.new_figure(ncols=len(qs), width=3.4, height=3.2)
    for ax, q in zip(axes, qs, strict=True):
        for (n, phi), g in table.groupby(["n", "phi"]):
            if len(g) == 1 and (int(n), float(g["rate"].iloc[0])) in across:
                continue
            ax.errorbar(g["rate"], g[f"{q}_ratio"], yerr=g[f"{q}_ratio_err"], marker="o",
                        ms=4, capsize=2, lw=0.8,
                        label=f"$N$ = {n}, $\\Phi$ = {phi - phi_j:+.4f}")
        ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel(plots.RATE_LABEL)
        ax.set_ylabel(plots.unit_label("ratio"))
        ax.set_title(_size_ratio_title(q, int(table["n_ref"].iloc[0])), fontsize=10)
    axes[0].legend(fontsize=7)
    return fig


def finite_size_phi_figure(table: pd.DataFrame, phi_j: float) -> Any | None:
    """X_N / X_ref against Phi = phi - phi_J, one panel per quantity, one curve per size and
    rate with at least FINITE_SIZE_MIN_PHIS shared phi; None when no rate has that many."""
    across = _rates_across_phi(table)
    if not across:
        return None
    qs = [q for q in FINITE_SIZE_QUANTITIES if f"{q}_ratio" in table]
    fig, axes = plots.new_figure(ncols=len(qs), width=3.4, height=3.2)
    for ax, q in zip(axes, qs, strict=True):
        for n, rate in across:
            g = table[(table["n"] == n) & (table["rate"] == rate)].sort_values("phi")
            ax.errorbar(g["phi"] - phi_j, g[f"{q}_ratio"], yerr=g[f"{q}_ratio_err"],
                        marker="o", ms=4, capsize=2, lw=0.8,
                        label=f"$N$ = {n}, $\\dot\\gamma$ = {rate:.2g}")
        ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
        ax.axvline(0.0, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel(plots.unit_label(r"$\Phi = \phi - \phi_J$"))
        ax.set_ylabel(plots.unit_label("ratio"))
        ax.set_title(_size_ratio_title(q, int(table["n_ref"].iloc[0])), fontsize=10)
    axes[0].legend(fontsize=7)
    return fig


def bagnold(ds: DataSet) -> dict[str, Any]:
    """The viscosity fits of ``fit_viscosity`` plus the corrected fit, as plain numbers."""
    vf, why = _try(fit_viscosity, ds.rows, ds.dim)
    if vf is None:
        return {"skipped": why}
    out: dict[str, Any] = {"points": vf.points.to_dict(orient="list"),
                           "left_out": vf.left_out.to_dict(orient="list"), "models": {}}
    for name, m in vf.models.items():
        out["models"][name] = m.to_dict()
    for name, fit_fixed in (("power_phi_J_fixed", fit_bagnold_fixed_phi_j),
                            ("power_corrected", fit_bagnold_corrected)):
        fit, why = _try(fit_fixed, vf.points, PHI_J[ds.dim])
        out["models"][name] = fit.to_dict() if fit is not None else {"skipped": why}
    out["distance_window"] = bagnold_distance_window(vf.points, PHI_J[ds.dim]).to_dict(
        orient="list")
    out["fit"] = vf
    return out


def newtonian(ds: DataSet) -> dict[str, Any]:
    """Overdamped data: S/rate as rate -> 0 below jamming, fitted with phi_J free."""
    # plateau candidates: every phi below the literature's phi_J (all of them when the data
    # stop below it); above it S/rate grows without bound as the rate falls
    top = min(float(ds.rows["phi"].max()) + 1e-6, max(OT_PHI_J_LATER))
    vf, why = _try(fit_viscosity, ds.rows, ds.dim, phi_j=top)
    if vf is None:
        return {"skipped": why}
    models = {k: vf.models[k].to_dict() for k in ("power", "inverse")}
    pts = vf.points
    phi, y = pts["phi"].to_numpy(float), pts["value"].to_numpy(float)
    pj = float(np.mean(OT_PHI_J_LATER))
    if pj > phi.max():
        fixed = _fit_model("power", phi, y, pts["err"].to_numpy(float) / y,
                           {"B": float(np.median(y * (pj - phi) ** 2)), "beta": 2.0,
                            "phi_J": pj}, {"phi_J": pj}, {"beta": (0.0, 50.0)}, {})
        models[f"power, phi_J = {pj:g}"] = fixed.to_dict()
    return {"points": pts.to_dict(orient="list"), "models": models, "fit": vf}


def overdamped_collapse(ds: DataSet, n_bootstrap: int, seed: int) -> list[dict[str, Any]]:
    """Scaling collapse of the overdamped S, S = |Phi|^y_phi S_(+-)(rate / |Phi|^alpha), as
    Olsson & Teitel determined phi_J and beta: with phi_J free, once with y_phi = Delta (the
    yield-stress relation, model section 12.5) and once with y_phi free. The viscosity
    exponent is beta = alpha - y_phi."""
    pj = float(np.mean(OT_PHI_J_LATER))
    out = []
    for label, fix in (("y_Φ = Δ", {"y_phi": float(ds.delta)}), ("all free", {})):
        fit, why = _try(fit_collapse, ds.rows, "S", ds.dim, n_bootstrap=n_bootstrap,
                        seed=seed, fix=fix or None,
                        initial={"phi_J": pj, "alpha": ds.delta + 2.7, "y_phi": ds.delta})
        if fit is None:
            out.append({"fit": label, "skipped": why})
            continue
        p, e = fit.params, fit.errors
        beta = np.asarray(fit.bootstrap["alpha"]) - np.asarray(fit.bootstrap["y_phi"])
        out.append({"fit": label, "undetermined": fit.undetermined,
                    "phi_J": p["phi_J"], "phi_J_err": e["phi_J"],
                    "alpha": p["alpha"], "alpha_err": e["alpha"], "y_phi": p["y_phi"],
                    "y_phi_err": e.get("y_phi"), "beta": p["alpha"] - p["y_phi"],
                    "beta_err": float(np.std(beta, ddof=1)) if beta.size > 1 else math.nan,
                    "quality": fit.quality,
                    "jammed_phis": int(ds.rows.loc[ds.rows["phi"] > p["phi_J"], "phi"].nunique())})
    return out


# --- figures -------------------------------------------------------------------------------------

_THEORY_NAMES = {"phi_J": r"$\phi_J$", "alpha": r"$\alpha$", "x_phi": r"$x_\Phi$",
                 "y_phi": r"$y_\Phi$", "x_gamma": r"$x_\gamma$", "y_gamma": r"$y_\gamma$"}


_WINDOW_AXES = {"rate_max": r"largest $\dot\gamma$ in the fit",
                "phi_max": r"largest $|\Phi|$ in the fit",
                "phi_min": r"smallest $|\Phi|$ in the fit (paper's rates)"}


# one colour per quantity in every panel, so that the S fit of y_phi reads as the S fits of
# phi_J and alpha beside it
_WINDOW_COLORS = {"T": "C0", "S": "C3"}


def window_figure(study: pd.DataFrame, kind: str, dim: int, delta: float) -> Any:
    """Fitted phi_J, alpha and |Phi| exponents against the window limit, with the theory's
    (solid) and Hatano's (dashed) values; the fits that failed (column fit_failed), sit at the
    overlap limit (at_overlap_limit) or were skipped (skipped), and the parameters they do not
    determine (NaN), left out."""
    exps = exponents(delta).as_dict()
    panels = [("phi_J", ("T", "S")), ("alpha", ("T", "S")), ("x_phi", ("T",)),
              ("y_phi", ("S",))]
    fig, axes = plots.new_figure(ncols=4, width=3.6, height=3.4)
    sub = study[study["window"] == kind].sort_values("limit")
    sub = sub[~sub["fit_failed"].astype(bool) & ~sub["at_overlap_limit"].astype(bool)
              & (sub["skipped"].fillna("") == "")]
    hatano = {**hatano_for(delta), "alpha": None}
    for ax, (name, quantities) in zip(axes, panels, strict=True):
        for q in quantities:
            color = _WINDOW_COLORS[q]
            g = sub[sub["quantity"] == q]
            if name not in g:
                continue
            g = g[np.isfinite(g[name].astype(float))]  # a parameter not determined: no value
            if not len(g):
                continue
            err = g[f"{name}_err"].fillna(0.0)
            ax.plot(g["limit"], g[name], "o-", color=color, ms=4, label=f"fit of {q}")
            ax.fill_between(g["limit"], g[name] - err, g[name] + err, color=color, alpha=0.2)
        ref = PHI_J[dim] if name == "phi_J" else exps.get(name)
        if ref is not None:
            ax.axhline(ref, color="k", lw=1.0, label="paper / theory")
        if hatano.get(name) is not None:
            ax.axhline(hatano[name], color="k", ls="--", lw=1.0, label="Hatano")
        ax.set_xscale("log")
        ax.set_xlabel(plots.unit_label(_WINDOW_AXES[kind]))
        ax.set_ylabel(plots.unit_label("fitted value"))
        ax.set_title(_THEORY_NAMES[name], fontsize=10)
        if name == "phi_J":
            ax.ticklabel_format(axis="y", useOffset=False)
        ax.legend(fontsize=7)
    what = {"rate_max": "rate", "phi_max": "largest |Phi|", "phi_min": "smallest |Phi|"}[kind]
    fig.suptitle(f"Fit-window study ({what}), D = {dim}, Delta = {delta:g}: free collapse fits "
                 "with bootstrap bands", fontsize=10)
    return fig


# --- the page -----------------------------------------------------------------------------------

def _count(value: Any) -> str:
    """An integer count, or – where there is none (NaN: no fit)."""
    return "–" if value is None or not np.isfinite(value) else str(int(value))


def _pm(value: float, err: float | None = None, digits: int = 3) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    if err is None or not np.isfinite(err):
        return f"{value:.{digits}g}"
    return f"{value:.{digits}g} ± {err:.2g}"


#: a table cell whose parameter the data do not determine; the reasons follow the table
_UNDETERMINED = "not determined ¶"


def _why_text(why: Mapping[str, str]) -> str:
    """'phi_J: why; alpha, x_phi: why' (the parameters of one reason together)."""
    by_reason: dict[str, list[str]] = {}
    for name, reason in why.items():
        by_reason.setdefault(reason, []).append(name)
    return "; ".join(f"{', '.join(names)}: {reason}" for reason, names in by_reason.items())


def _fit_cell(value: float | None, err: float | None, undetermined: bool,
              digits: int = 3) -> str:
    """A fitted value with its error, or ``_UNDETERMINED``."""
    return _UNDETERMINED if undetermined else _pm(value, err, digits)


def _undetermined_note(whys: Sequence[tuple[str, str]]) -> list[str]:
    """The footnote of the ``_UNDETERMINED`` cells of a table: (row, ``_why_text``) pairs."""
    whys = [(label, why) for label, why in whys if why]
    if not whys:
        return []
    return ["", "¶ Not determined by these data: "
            + "; ".join(f"{label}: {why}" for label, why in whys) + "."]


def _model_value(m: dict[str, Any], name: str, digits: int = 3) -> str:
    why = m.get("undetermined", {}).get(name)
    return f"not determined ({why})" if why else _pm(m["params"].get(name),
                                                     m["errors"].get(name), digits)


def _model_line(m: dict[str, Any], name: str) -> str:
    if "skipped" in m:
        return f"| {name} | skipped: {m['skipped']} | | |"
    p = m["params"]
    beta = _model_value(m, "beta") if "beta" in p else "–"
    pj = _model_value(m, "phi_J" if "phi_J" in p else "phi_c", 5)
    return f"| {name} | {beta} | {pj} | {m['chi2_per_dof']:.3g} ({m['dof']} dof) |"


@dataclass
class Report:
    """What ``build_report`` made: the page, the numbers and the files."""

    page: str
    numbers: dict[str, Any]
    files: list[Path]
    seconds: float


def _closer(value: float, err: float, theory: float, hatano: float | None) -> str:
    """Distances of a fitted value from the theory's and Hatano's, in standard errors."""
    err = err if np.isfinite(err) and err > 0 else math.nan
    text = f"{(value - theory) / err:+.1f} σ from the theory"
    if hatano is not None:
        text += f", {(value - hatano) / err:+.1f} σ from Hatano"
    return text


def _verdict(table: list[dict[str, Any]], exps: Any, delta: float) -> list[str]:
    """In words: the free fits in the paper's window against the theory and (linear springs)
    Hatano."""
    hat = hatano_for(delta)
    hatano_alpha = ({"T": hat["x_phi"] / hat["x_gamma"], "S": hat["y_phi"] / hat["y_gamma"]}
                    if hat else {})
    against = "the theory and Hatano's exponents" if hat else "the theory"
    out = [f"**In short** (free collapse fits in the paper's rate window, against {against}; "
           "bootstrap errors):", ""]
    for e in table:
        if e["window"] != "paper window" or "fit" not in e:
            continue
        q = e["quantity"]
        name = {"T": "x_phi", "S": "y_phi", "omega": "z_phi"}[q]
        f, r = e["fit"], e["errors"]
        if e["undetermined"]:
            out.append(f"- {q}: not a meaningful fit; not determined by these data: "
                       f"{_why_text(e['undetermined'])}.")
            continue
        out.append(f"- {q}: {name} = {_pm(f[name], r[name])} "
                   f"({_closer(f[name], r[name], getattr(exps, name), hat.get(name))}); "
                   f"α = {_pm(f['alpha'], r['alpha'])} "
                   f"({_closer(f['alpha'], r['alpha'], exps.alpha, hatano_alpha.get(q))}); "
                   f"φ_J = {_pm(f['phi_J'], r['phi_J'], 5)}; collapse quality "
                   f"{_pm(e['quality_fit'])} (free) against {_pm(e['quality_theory'])} "
                   "(theory).")
    if len(out) == 2:
        return []
    return [*out, ""]


#: the |Phi| exponent of each quantity's collapse
_PHI_EXPONENT_OF = {"T": "x_phi", "S": "y_phi", "omega": "z_phi"}


def _against(value: float | None, err: float | None, theory: float, digits: int = 3) -> str:
    """'2.70 ± 0.04 (3; −7.5 σ)': a fitted value, the theory's and the distance in errors."""
    if value is None or not np.isfinite(value):
        return "–"
    sigma = (f"; {(value - theory) / err:+.1f} σ" if err is not None and np.isfinite(err)
             and err > 0 else "")
    return f"{_pm(value, err, digits)} ({theory:.3g}{sigma})"


def _lowest_rate_amplitude(amps: list[dict[str, Any]], quantity: str) -> str:
    """The amplitude at phi_J at the lowest rate measured there, in units of the paper's
    (the weighted mean where several packings ran at that rate)."""
    rows = [a for a in amps if a["quantity"] == quantity and np.isfinite(a["err"])
            and a["err"] > 0]
    if not rows:
        return "–"
    rate = min(a["rate"] for a in rows)
    at = [a for a in rows if a["rate"] == rate]
    w = np.array([(a["paper"] / a["err"]) ** 2 for a in at])
    ratio = float(np.sum(w * np.array([a["ratio"] for a in at])) / np.sum(w))
    return f"{_pm(ratio, 1 / math.sqrt(float(np.sum(w))), 2)} at {rate:.2g}"


def _beta_against_four(model: dict[str, Any]) -> str:
    """A Bagnold fit's beta against the theory's 4 ('–' for a skipped fit)."""
    if "params" not in model:
        return "–"
    if "beta" in model.get("undetermined", {}):
        return _model_value(model, "beta")
    return _against(model["params"]["beta"], model["errors"].get("beta"), 4.0)


def _near_beta(bag: dict[str, Any]) -> str:
    """beta with the paper's phi_J from the points within BAGNOLD_NEAR of it (the widest
    such fit of the distance window), with its point count; '–' with fewer than 3 there."""
    window = pd.DataFrame(bag.get("distance_window", {}))
    if window.empty:
        return "–"
    # |Phi| = phi_J - phi carries rounding: 0.64455 - 0.62455 is not exactly 0.02
    near = window[window["abs_phi_max"] <= BAGNOLD_NEAR * (1 + 1e-9)]
    if near.empty:
        return "–"
    r = near.iloc[-1]
    return f"{_against(r['beta'], r['err'], 4.0)}, {int(r['n'])} φ"


def _glance_lines(sets: Sequence[tuple[DataSet, dict[str, Any]]]) -> list[str]:
    """The headline numbers of the paper's model, one table for all its data sets: the rate
    exponents at phi_J, the free collapse in the paper's window, the amplitudes at phi_J and
    the Bagnold exponent, each against the theory for the data set's Delta."""
    sets = [(ds, e) for ds, e in sets if ds.paper_model and "collapse" in e]
    if not sets:
        return []
    lines = ["## At a glance", "",
             "The headline numbers of the sections below, against the paper's theory for each "
             "data set's Δ (in brackets, with the distance in standard errors). Rate "
             "exponents: straight-line fits at the paper's φ_J over the rates of its window "
             "(x_γ, y_γ, z_γ for T, S, ω), per system size. |Φ| exponent and α: the free "
             "collapse fits of the paper's window (φ_J free too). Amplitude: X/γ̇^(rate "
             "exponent) at φ_J and the lowest rate run there, in units of the paper's, per "
             "system size. Each section names the rows behind its numbers.", "",
             "| data set | X | rate exponent at φ_J | free \\|Φ\\| exponent | free α "
             "| collapse quality, free / theory | amplitude at φ_J (× paper's) |",
             "|---|---|---|---|---|---|---|"]
    bagnold_rows = []
    undetermined: list[tuple[str, str]] = []
    for ds, entry in sets:
        exps = exponents(ds.delta)
        name = f"D = {ds.dim}, Δ = {ds.delta:g}"
        main_n = reference_n(ds.rows)
        by_size = {int(n): fits for n, fits in entry.get("rate_exponents_by_size", {}).items()}
        by_size.setdefault(main_n, entry.get("rate_exponents_at_phi_j", []))
        amps_by_size = {int(n): a for n, a in entry.get("amplitudes_by_size", {}).items()}
        amps_by_size.setdefault(main_n, entry.get("amplitudes", []))
        for q in ("T", "S", "omega"):
            slopes = [_against(r["exponent"], r["err"], r["theory"])
                      + (f", N = {n}" if len(by_size) > 1 else "")
                      for n, fits in sorted(by_size.items()) for r in fits if r["quantity"] == q]
            fit = next((e for e in entry["collapse"]
                        if e["window"] == "paper window" and e["quantity"] == q), None)
            key = _PHI_EXPONENT_OF[q]
            if fit is not None and "fit" in fit:
                f, r, why = fit["fit"], fit["errors"], fit["undetermined"]
                phi_exp = (_UNDETERMINED if key in why else
                           _against(f[key], r[key], getattr(exps, key)))
                alpha = (_UNDETERMINED if "alpha" in why else
                         _against(f["alpha"], r["alpha"], exps.alpha))
                if why:
                    undetermined.append((f"{name} {q}", _why_text(why)))
                quality = f"{_pm(fit['quality_fit'])} / {_pm(fit['quality_theory'])}"
            else:
                phi_exp, alpha, quality = "skipped", "–", "–"
            amplitude = ("; ".join(_lowest_rate_amplitude(amps, q)
                                   + (f", N = {n}" if len(amps_by_size) > 1 else "")
                                   for n, amps in sorted(amps_by_size.items()))
                         if ds.delta == 1.0 else "none (the paper's are for Δ = 1)")
            lines.append(f"| {name}, N = {main_n} | {q} | {'; '.join(slopes) or '–'} | "
                         f"{phi_exp} | {alpha} | {quality} | {amplitude} |")
        bag = entry.get("bagnold", {})
        if "skipped" in bag:
            bagnold_rows.append(f"| {name} | – | skipped: {bag['skipped']} | | | |")
            continue
        models = bag.get("models", {})
        fixed, free = models.get("power_phi_J_fixed", {}), models.get("power", {})
        four = models.get("power_beta4", {})

        free_text = _beta_against_four(free)
        if "params" in free:
            free_text += f" at φ_J = {_model_value(free, 'phi_J', 5)}"
        four_text = (f"{_model_value(four, 'phi_J', 5)} (χ²/dof {four['chi2_per_dof']:.2g})"
                     if "params" in four else "–")
        bagnold_rows.append(f"| {name} | {len(bag['points']['phi'])} | "
                            f"{_beta_against_four(fixed)} | {_near_beta(bag)} | {free_text} | "
                            f"{four_text} |")
    lines += _undetermined_note(undetermined)
    lines += ["", "The Bagnold coefficient S/γ̇² below φ_J, B |φ_J − φ|^−β (the paper's β is 4 "
              "for every Δ; Vågberg, Olsson & Teitel (2016) measured 5.0 ± 0.4 with a "
              "correction to scaling):", "",
              "| data set | φ on their plateau | β, the paper's φ_J "
              f"| the same, \\|Φ\\| ≤ {BAGNOLD_NEAR:g} | β, φ_J free "
              "| φ_J with β = 4 imposed |", "|---|---|---|---|---|---|", *bagnold_rows, ""]
    return lines


def _exponent_phrases(fits: list[dict[str, Any]]) -> str:
    """'T: 1.21 ± 0.02 (+0.6 σ from the theory, ...); S: ...' of rate fits at phi_J."""
    return "; ".join(f"{r['quantity']}: {_pm(r['exponent'], r['err'])} "
                     f"({_closer(r['exponent'], r['err'], r['theory'], r['hatano'])})"
                     for r in fits)


def _inertial_section(ds: DataSet, out: Path, n_bootstrap: int, seed: int,
                      numbers: dict[str, Any], files: list[Path],
                      other_sizes: Mapping[int, list[dict[str, Any]]] | None = None
                      ) -> list[str]:
    """The analyses of one inertial data set (one system size); ``other_sizes``: the rate
    fits at phi_J of the other sizes (``rate_exponents_by_size``), for the summary."""
    exps = exponents(ds.delta)
    dd = derived_exponents(exps)
    model = ("the paper's model" if ds.delta == 1.0
             else "the paper's model with this contact exponent")
    lines = [f"## D = {ds.dim}, Δ = {ds.delta:g}, inertial ({model})", "",
             f"Rows: {ds.provenance()}.", ""]
    win = _window(ds.rows, ds.dim)
    lo, hi = PAPER_WINDOW[ds.dim]
    lines += [f"The paper's rate window for D = {ds.dim} is {lo:g} .. {hi:g}; "
              f"{ds.provenance(win)}.", ""]
    # Fig. 1 in the window (if any rows) and over all rates
    lines += ["### Fig. 1: collapse at the paper's φ_J, exponents and amplitudes", ""]
    for label, rows, stem in (("paper window", win, "window"), ("all rates", ds.rows, "all")):
        if len(rows) == 0:
            lines += [f"- {label}: no rows yet.", ""]
            continue
        scaled = scale(rows)
        figs = []
        for q in ("T", "S", "omega"):
            name = f"{ds.key}-collapse-{stem}-{q}"
            files += plots.save_figure(plots.collapse_figure(scaled, q, exps), out, name,
                                       ("png",))
            figs.append(f"![{q}, {label}](figures/{name}.png){{ width=32% }}")
        lines += [f"**{label}** ({ds.provenance(rows)}):", "", " ".join(figs), ""]
    table = collapse_table(ds, n_bootstrap, seed)
    numbers["collapse"] = table
    verdict = _verdict(table, exps, ds.delta)
    slopes = rate_exponents_at_phi_j(ds)
    if slopes:
        verdict[-1:-1] = ["- At φ_J itself, the rate exponents fitted directly: "
                          + _exponent_phrases(slopes) + "."]
    for n, fits in (other_sizes or {}).items():
        verdict[-1:-1] = [f"- At φ_J, N = {n} ({fits[0]['n_rates']} rates; finite-size "
                          f"section): {_exponent_phrases(fits)}."]
    lines[4:4] = verdict
    lines += ["Collapse quality (Houdayer-Hartmann χ² per overlapping point, 1 is a perfect "
              "collapse within errors) at the theory's values and for a free fit of φ_J, α and "
              "the |Φ| exponent:", "",
              "| window | quantity | rows | quality, theory | quality, free fit | free φ_J "
              "| free α | free \\|Φ\\| exponent |",
              "|---|---|---|---|---|---|---|---|"]
    for e in table:
        if "fit" not in e:
            lines.append(f"| {e['window']} | {e['quantity']} | {e['rows']} | "
                         f"{_pm(e['quality_theory'])} | skipped | | | |")
            continue
        f, r, why = e["fit"], e["errors"], e["undetermined"]
        key = {"T": "x_phi", "S": "y_phi", "omega": "z_phi"}[e["quantity"]]
        lines.append(f"| {e['window']} | {e['quantity']} | {e['rows']} | "
                     f"{_pm(e['quality_theory'])} | {_pm(e['quality_fit'])}"
                     f"{' §' if e['at_overlap_limit'] else ''} | "
                     f"{_fit_cell(f['phi_J'], r['phi_J'], 'phi_J' in why, 5)} | "
                     f"{_fit_cell(f['alpha'], r['alpha'], 'alpha' in why)} | "
                     f"{key} = {_fit_cell(f[key], r[key], key in why)} |")
    notes = [f"{e['window']} {e['quantity']}: {e['skipped']}" for e in table if "fit" not in e]
    if notes:
        lines += ["", "Skipped: " + "; ".join(notes) + "."]
    lines += _undetermined_note([(f"{e['window']} {e['quantity']}",
                                  _why_text(e.get("undetermined", {}))) for e in table])
    if any(e.get("at_overlap_limit") for e in table):
        lines += ["", f"§ {OVERLAP_LIMIT_NOTE}."]
    hatano_text = (" Hatano (linear springs): x_Φ = 2.5, x_γ = 1.3 (α = 1.92), y_Φ = 1.2, "
                   "y_γ = 0.57 (α = 2.11)." if hatano_for(ds.delta) else "")
    lines += ["", f"Theory (Δ = {ds.delta:g}): x_Φ = {exps.x_phi:.3g}, y_Φ = {exps.y_phi:.3g}, "
              f"z_Φ = {exps.z_phi:.3g}, α = {exps.alpha:.3g}, φ_J = {PHI_J[ds.dim]}."
              f"{hatano_text}", ""]

    # fit-window study
    study = fit_window_study(ds.rows, ds.dim, n_bootstrap=n_bootstrap, seed=seed)
    numbers["fit_window"] = study.to_dict(orient="records")
    lines += ["### Fit-window study", "",
              "Free collapse fits of T and S on nested windows of the rows above: all rates up "
              "to a largest one (rate_max), all |Φ| up to a largest one (phi_max), and the "
              "paper's rate window without the points nearest φ_J (phi_min: |Φ| at least "
              "the limit; where a small system's own jamming density matters most). "
              "Bootstrap bands: one standard deviation. If the paper's argument holds, the "
              "fits move "
              + ("from Hatano's set " if hatano_for(ds.delta) else "")
              + "towards the theory's values as the largest rate falls.", ""]
    if len(study):
        atomic_write(out / f"{ds.key}-fit_window.csv",
                     lambda tmp: study.to_csv(tmp, index=False))
        files.append(out / f"{ds.key}-fit_window.csv")
        for kind in ("rate_max", "phi_max", "phi_min"):
            if (study["window"] == kind).any():
                name = f"{ds.key}-fit-window-{kind}"
                files += plots.save_figure(window_figure(study, kind, ds.dim, ds.delta), out,
                                           name, ("png",))
                lines += [f"![fit window {kind}](figures/{name}.png)", ""]
        lines += ["| window | limit | quantity | points (overlapping: fit / theory; a fit needs "
                  "a third) | φ_J | α | "
                  "\\|Φ\\| exponent | rate exponent | quality fit / theory |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for _, r in study.iterrows():
            head = (f"| {r['window']} | {r['limit']:.3g} | {r['quantity']} | "
                    f"{int(r['n_points'])} ({_count(r.get('n_overlap'))} / "
                    f"{_count(r['n_overlap_theory'])}) | ")
            if r["skipped"]:
                lines.append(head + f"skipped ‡ | | | | – / {_pm(r['quality_theory'])} |")
                continue
            a, b = ("x_phi", "x_gamma") if r["quantity"] == "T" else ("y_phi", "y_gamma")
            lines.append(head + " | ".join(
                _fit_cell(r[n], r[n + "_err"], bool(r["undetermined"]) and np.isnan(r[n]), d)
                for n, d in (("phi_J", 5), ("alpha", 3), (a, 3), (b, 3)))
                + f" | {_pm(r['quality'])} / "
                f"{_pm(r['quality_theory'])}{' †' if r['fit_failed'] else ''}"
                f"{' §' if r['at_overlap_limit'] else ''} |")
        failed = study[study["fit_failed"].astype(bool)]
        if len(failed):
            lines += ["", "† The free fit collapses these rows worse than the theory's values "
                      "do: it did not find the best φ_J gap, or the window has too few "
                      "overlapping points to determine it. Their parameters say nothing ("
                      + ", ".join(f"{r['window']} {r['limit']:.3g} {r['quantity']}"
                                  for _, r in failed.iterrows()) + ")."]
        limited = study[study["at_overlap_limit"]]
        if len(limited):
            lines += ["", f"§ {OVERLAP_LIMIT_NOTE}; left out of the figure ("
                      + ", ".join(f"{r['window']} {r['limit']:.3g} "
                                                 f"{r['quantity']}"
                                                 for _, r in limited.iterrows()) + ")."]
        skipped = study[study["skipped"] != ""]
        if len(skipped):
            lines += ["", "‡ No fit: " + "; ".join(
                f"{r['window']} {r['limit']:.3g} {r['quantity']}: {r['skipped']}"
                for _, r in skipped.iterrows()) + "."]
        lines += _undetermined_note([(f"{r['window']} {r['limit']:.3g} {r['quantity']}",
                                      r["undetermined"]) for _, r in study.iterrows()])
        lines.append("")
    else:
        lines += ["Not enough rows for any window yet.", ""]

    # Bagnold
    lines += ["### Fig. 2: the Bagnold coefficient S/γ̇² below φ_J", ""]
    bag = bagnold(ds)
    if "skipped" in bag:
        lines += [f"Skipped: {bag['skipped']}.", ""]
        numbers["bagnold"] = bag
    else:
        vf = bag.pop("fit")
        numbers["bagnold"] = bag
        fa, fb = plots.viscosity_figures(ds.rows, ds.dim, vf)
        f2b, f2b_text = _fig2b(ds)
        if f2b is not None:
            fb = plots.fig2b_figure(f2b)
            numbers["fig2b"] = f2b.to_dict()
        for fig, suffix in ((fa, "a"), (fb, "b")):
            name = f"{ds.key}-viscosity-{suffix}"
            files += plots.save_figure(fig, out, name, ("png",))
        pts = vf.points
        lines += [f"Points: the rate → 0 plateau of S/γ̇² at {len(pts)} φ below φ_J "
                  f"({', '.join(f'{p:.5g}' for p in pts['phi'])}; values at the rates "
                  f"{', '.join(f'{r:.2g}' for r in pts['rate'])}). A φ's value is that of "
                  "its lowest rate known to "
                  f"{100 * PLATEAU_MAX_REL_ERR:.0f} % or better; the φ is on its plateau "
                  "when it and the next rate up agree within "
                  f"{100 * PLATEAU_RTOL:.0f} % plus two errors (the seeds of a rate "
                  "averaged), and so do the noisier rates below it: these can take a φ off "
                  "its plateau but not put it on one.", ""]
        if not vf.left_out.empty:
            lines += ["Left out, not on a plateau: " + "; ".join(
                f"φ = {r.phi:.5g} (Φ = {r.phi - PHI_J[ds.dim]:+.4g}): {r.reason}"
                for r in vf.left_out.itertuples()) + ".", ""]
        lines += [f"![viscosity a](figures/{ds.key}-viscosity-a.png){{ width=48% }} "
                  f"![viscosity b](figures/{ds.key}-viscosity-b.png){{ width=48% }}", "",
                  *f2b_text,
                  "| model | β | φ_J (or φ_c) | χ²/dof |", "|---|---|---|---|"]
        for name in ("power", "power_beta4", "power_phi_J_fixed", "power_corrected", "inverse"):
            lines.append(_model_line(bag["models"][name], name))
        lines += ["", f"Theory: β = {-dd['bagnold_viscosity']:.3g} (the paper's 4 for Δ = 1). "
                  f"Vågberg, Olsson & Teitel (2016), with a correction-to-scaling term: "
                  f"β = {BETA_VOT[0]} ± {BETA_VOT[1]}. `power_phi_J_fixed` is B|Φ|^-β with "
                  "φ_J fixed at the paper's, `power_corrected` "
                  f"B|Φ|^-β(1 + c|Φ|^{CORRECTION_OMEGA:g}) with the same φ_J.", ""]
        lines += _local_beta_lines(pts, PHI_J[ds.dim])
        lines += _distance_window_lines(pts, PHI_J[ds.dim])
    lines += _omega_envelope_lines(ds, out, numbers, files)

    # amplitudes (the paper's table is for linear springs)
    amps = amplitudes_at_phi_j(ds) if ds.delta == 1.0 else []
    numbers["amplitudes"] = amps
    lines += ["### Amplitudes at φ_J", ""]
    if ds.delta != 1.0:
        lines += [f"The paper gives amplitudes for Δ = 1 only; none to compare at Δ = "
                  f"{ds.delta:g}.", ""]
    if amps:
        lines += ["At φ = φ_J the scaling forms reduce to T = A_T (t_D γ̇)^{x_γ}, "
                  "S = A_S (s_D γ̇)^{y_γ}, ω = A_ω (w_D γ̇)^{z_γ} when the scaling functions "
                  "tend to x^p with unit prefactor (the normalisation shearjam's figures "
                  "draw). Measured X/γ̇^p against the paper's amplitude combination:", "",
                  "| quantity | rate | seed | measured X/γ̇^p | paper | ratio |",
                  "|---|---|---|---|---|---|"]
        for a in amps:
            lines.append(f"| {a['quantity']} | {a['rate']:.3g} | {a['seed']} | "
                         f"{_pm(a['value'], a['err'])} | {a['paper']:.3g} | {a['ratio']:.3g} |")
        lines.append("")
    elif ds.delta == 1.0:
        lines += ["No rows at φ = φ_J in the paper's window yet.", ""]
    numbers["rate_exponents_at_phi_j"] = slopes
    if slopes:
        lines += ["The rate exponents at φ_J directly (straight-line fits of log X against "
                  f"log γ̇ over the {slopes[0]['n_rows']} rows at {slopes[0]['n_rates']} rates "
                  "of the paper's window at φ = φ_J), against the theory's and Hatano's "
                  "(linear springs only):", "",
                  "| quantity | fitted exponent | theory | Hatano | χ²/dof |",
                  "|---|---|---|---|---|"]
        for r in slopes:
            lines.append(f"| {r['quantity']} | {_pm(r['exponent'], r['err'])} | "
                         f"{r['theory']:.3g} | {_pm(r['hatano'])} | "
                         f"{_pm(r['chi2_per_dof'])} |")
        lines.append("")
    return lines


def _fig2b(ds: DataSet) -> tuple[Any, list[str]]:
    """The paper's Fig. 2(b) (``limits.fig2b``) where the paper gives phi_c for this D, and
    the sentence under Fig. 2 that reads it; (None, []) elsewhere."""
    if ds.dim not in PAPER_PHI_C:
        return None, []
    try:
        f = fig2b(ds.rows, ds.dim, PHI_J[ds.dim])
    except InsufficientDataError as exc:
        return None, [f"Fig. 2(b) not drawn: {exc}.", ""]
    inv, pw = f.inverse, f.power
    inv_text = (f"C/(φ_c − φ) with φ_c = {f.phi_c:g} held fixed, on the {inv.n_points} "
                f"plateaus below it: χ²/dof = {inv.chi2_per_dof:.3g}" if inv is not None
                else f"C/(φ_c − φ) not fitted ({f.inverse_reason})")
    return f, [f"Fig. 2(b) (right) sets the paper's two readings side by side: {inv_text}; "
               f"B|φ_J − φ|^−{pw.params['beta']:g} with the paper's φ_J and β held fixed, "
               f"on all {pw.n_points} plateaus: χ²/dof = {pw.chi2_per_dof:.3g}. "
               f"{f.n_beyond_phi_c} plateau(s) and {f.rows_beyond_phi_c} rows of any rate lie "
               f"at φ_c ≤ φ < φ_J with a finite S, where the inverse law has diverged "
               "(the paper's argument against it).", ""]


def _omega_envelope_lines(ds: DataSet, out: Path, numbers: dict[str, Any],
                          files: list[Path]) -> list[str]:
    """Fig. 3: omega in the jammed phase as the rate goes to zero, against Phi^z_phi."""
    z_theory = exponents(ds.delta).z_phi
    lines = ["### Fig. 3: ω in the jammed phase", ""]
    try:
        env = fit_omega_envelope(ds.rows, ds.dim, phi_j=PHI_J[ds.dim])
    except ConfigError as exc:
        numbers["omega_envelope"] = {"error": str(exc)}
        return lines + [f"Not fitted: {exc}.", ""]
    numbers["omega_envelope"] = env.to_dict()
    name = f"{ds.key}-omega-envelope"
    files += plots.save_figure(plots.omega_figure(ds.rows, ds.dim, env, PHI_J[ds.dim]), out,
                               name, ("png",))
    fit = env.fit
    z = fit.params.get("z_phi", math.nan)
    value = (_pm(z, fit.errors.get("z_phi")) if math.isfinite(z)
             else not_determined(fit.undetermined.get("z_phi", "the fit failed")))
    lines += [f"[![omega envelope](figures/{name}.png){{ width=48% }}](figures/{name}.png)", "",
              f"The rate → 0 plateau of ω at {len(env.points)} φ above φ_J, fitted with "
              f"A_ω Φ^z_Φ at the paper's φ_J: z_Φ = {value} (theory {z_theory:g}; "
              f"χ²/dof = {fit.chi2_per_dof:.3g}).", ""]
    return lines


def _seed_section(ds: DataSet, numbers: dict[str, Any]) -> list[str]:
    table = seed_scatter_table(ds.rows)
    numbers["seeds"] = table.to_dict(orient="records")
    if table.empty:
        return []
    qs = [q for q in FINITE_SIZE_QUANTITIES if f"{q}_chi2_dof" in table]
    lines = ["### Seeds: the blocking errors against independent packings", "",
             f"{len(table)} points were run from {int(table['seeds'].min())} to "
             f"{int(table['seeds'].max())} packings (seeds). If the blocking errors are "
             "honest, the seeds scatter about their weighted mean with χ²/dof near 1 (its "
             f"spread for {int(table['seeds'].median())} seeds is wide, so read the median "
             "and the pooled value); where it is well above 1 the single-run errors are too "
             "small by about its square root.", "",
             "| quantity | pooled χ²/dof | median χ²/dof | median scatter / error | points "
             "with χ²/dof > 4 |", "|---|---|---|---|---|"]
    for q in qs:
        c = table[f"{q}_chi2_dof"].dropna()
        dof = (table.loc[c.index, "seeds"] - 1).to_numpy(float)
        pooled = float(np.sum(c.to_numpy(float) * dof) / np.sum(dof)) if len(c) else math.nan
        lines.append(f"| {q} | {pooled:.3g} | {c.median():.3g} | "
                     f"{table[f'{q}_scatter_ratio'].median():.3g} | {int((c > 4).sum())} of "
                     f"{len(c)} |")
    return lines + [""]


def _seed_text(row: pd.Series) -> str:
    seed = row.get("seed")
    return "" if seed is None or pd.isna(seed) else f", seed {int(seed)}"


def _stationarity_section(ds: DataSet, numbers: dict[str, Any]) -> list[str]:
    table = stationarity_table(ds.rows)
    numbers["stationarity"] = table.to_dict(orient="records")
    if table.empty:
        return []
    cols = [f"{q}_halves_z" for q in table["quantity"]]
    z = ds.rows[cols].abs()
    flagged = ds.rows[(z > DRIFT_Z).any(axis=1)].sort_values(["n", "phi", "rate"])
    phi_j = PHI_J.get(ds.dim, math.nan)
    lines = ["### Stationarity: the two halves of each measured window", "",
             f"Each row's measured window cut in two: z = (second half - first half) over "
             f"their blocking errors, over all {len(ds.rows)} rows (all N). For stationary "
             "series with honest errors the rms of z is about 1 and |z| > "
             f"{DRIFT_Z:g} is rare. The test is weak against a slow trend, which also "
             "inflates the errors of each half.", "",
             "| quantity | rows | rms z | rows with \\|z\\| > 3 | expected if normal |",
             "|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lines.append(f"| {r['quantity']} | {int(r['rows'])} | {r['rms_z']:.3g} | "
                     f"{int(r['drifting'])} | {r['expected']:.2g} |")
    if len(flagged):
        lines += ["", "Rows with |z| > 3 in any of them: "
                  + "; ".join(f"N = {int(r['n'])}, Φ = {r['phi'] - phi_j:+.4f}, "
                              f"γ̇ = {r['rate']:.3g}{_seed_text(r)} ("
                              + ", ".join(f"{c.removesuffix('_halves_z')} {r[c]:+.1f}"
                                          for c in cols if abs(r[c]) > DRIFT_Z) + ")"
                              for _, r in flagged.iterrows()) + "."]
    return lines + [""]


def _finite_size_section(ds: DataSet, table: pd.DataFrame, out: Path,
                         numbers: dict[str, Any], files: list[Path],
                         by_size: Mapping[int, list[dict[str, Any]]], n_bootstrap: int,
                         seed: int) -> list[str]:
    """Every other size against the reference one, point by point, the rate fits at phi_J of
    each size (``by_size``: ``rate_exponents_by_size`` of all the rows) and the free collapse
    of each size on the shared points (``collapse_by_size``)."""
    ref_n = reference_n(ds.rows)
    others = sorted(int(n) for n in pd.unique(ds.rows["n"]) if int(n) != ref_n)
    lines = [f"### Finite size: N = {', '.join(map(str, others))} against N = {ref_n}", "",
             f"The fits above use the N = {ref_n} rows only. Rows at other sizes: "
             f"{ds.provenance(ds.rows[ds.rows['n'] != ref_n])}.", ""]
    numbers["finite_size"] = table.to_dict(orient="records")
    if table.empty:
        return lines + [f"None of them shares a (φ, γ̇) with the N = {ref_n} rows yet.", ""]
    qs = [q for q in FINITE_SIZE_QUANTITIES if f"{q}_z" in table]
    name = f"{ds.key}-finite-size"
    files += plots.save_figure(finite_size_figure(table, PHI_J[ds.dim]), out, name, ("png",))
    phi_fig = finite_size_phi_figure(table, PHI_J[ds.dim])
    if phi_fig is not None:
        files += plots.save_figure(phi_fig, out, f"{name}-phi", ("png",))
    worst = {q: float(np.nanmax(np.abs(table[f"{q}_z"]))) for q in qs}
    agree = [q for q in qs if worst[q] <= 2.0]
    differ = [q for q in qs if worst[q] > 2.0]
    summary = (f"At the {len(table)} shared points, " + (
        f"{', '.join(agree)} agree within 2 combined errors everywhere" if agree else "")
        + ("; " if agree and differ else "") + (
        "; ".join(f"{q} differs by up to {worst[q]:.1f} errors (ratios "
                  f"{np.nanmin(table[q + '_ratio']):.3g} to "
                  f"{np.nanmax(table[q + '_ratio']):.3g})" for q in differ))
        + ". The errors are single-run blocking errors (possibly low where they did not "
          "converge).")
    lines += [summary, "", f"![finite size](figures/{name}.png)", ""]
    if phi_fig is not None:
        lines += ["The same ratios against Φ at each rate shared at "
                  f"{FINITE_SIZE_MIN_PHIS} or more φ:", "",
                  f"![finite size against Φ](figures/{name}-phi.png)", ""]
    lines += ["| N | Φ | rate | " + " | ".join(f"{q}(N)/{q}({ref_n}) (z)" for q in qs) + " |",
              "|---|---|---|" + "---|" * len(qs)]
    for _, r in table.iterrows():
        cells = [f"{r[q + '_ratio']:.3g} ({r[q + '_z']:+.1f})" for q in qs]
        lines.append(f"| {int(r['n'])} | {r['phi'] - PHI_J[ds.dim]:+.4f} | {r['rate']:.3g} | "
                     + " | ".join(cells) + " |")
    numbers["rate_exponents_by_size"] = {str(n): fits for n, fits in by_size.items()}
    if len(by_size) > 1:
        sizes = list(by_size)
        lines += ["", "The rate exponents at φ_J (as above: straight-line fits over the paper's "
                  "window at φ = φ_J) for each size on its own:", "",
                  "| quantity | " + " | ".join(f"N = {n} ({by_size[n][0]['n_rates']} rates)"
                                             for n in sizes) + " | theory |",
                  "|---|" + "---|" * (len(sizes) + 1)]
        for k, fit in enumerate(by_size[sizes[0]]):
            cells = [_pm(by_size[n][k]["exponent"], by_size[n][k]["err"]) for n in sizes]
            lines.append(f"| {fit['quantity']} | " + " | ".join(cells)
                         + f" | {fit['theory']:.3g} |")
    amps_by_size = amplitudes_by_size(ds) if ds.delta == 1.0 else {}
    numbers["amplitudes_by_size"] = {str(n): amps for n, amps in amps_by_size.items()}
    if any(n in amps_by_size for n in others):
        sizes = [ref_n, *others]
        lines += ["", "The amplitudes at φ_J (X/γ̇^p, in units of the paper's, at the lowest "
                  "rate each size ran at φ_J) for each size on its own:", "",
                  "| quantity | " + " | ".join(f"N = {n}" for n in sizes) + " |",
                  "|---|" + "---|" * len(sizes)]
        for q in ("T", "S", "omega"):
            lines.append(f"| {q} | " + " | ".join(
                _lowest_rate_amplitude(amps_by_size.get(n, []), q) for n in sizes) + " |")
    lines += _collapse_by_size_lines(collapse_by_size(ds, ref_n, n_bootstrap=n_bootstrap,
                                                      seed=seed), numbers)
    return lines + [""]


def _collapse_by_size_lines(fits: pd.DataFrame, numbers: dict[str, Any]) -> list[str]:
    numbers["collapse_by_size"] = fits.to_dict(orient="records")
    if fits.empty:
        return []
    lines = ["", "The free collapse (φ_J, α and the |Φ| exponent free, as in the fit-window "
             "study) of each size on the points the two sizes share, seeds averaged: if "
             "the N = 1000 exponents were a finite-size effect, the larger system's would "
             "differ from them on the same points.", "",
             "| quantity | N | points (φ) | overlapping: fit / theory | φ_J | α | \\|Φ\\| "
             "exponent | quality fit / theory |", "|---|---|---|---|---|---|---|---|"]
    pair = fits["n"].where(fits["n"] > fits["vs"], fits["vs"])  # the larger size of a pair
    for r in fits.assign(_pair=pair).sort_values(["_pair", "quantity", "n"]).itertuples():
        head = (f"| {r.quantity} | {r.n} | {r.points} ({r.phis}) | "
                f"{_count(r.n_overlap)} / {r.n_overlap_theory} | ")
        if r.skipped:
            lines.append(head + f"skipped: {r.skipped} | | | – / {_pm(r.quality_theory)} |")
            continue
        a = "x_phi" if r.quantity == "T" else "y_phi"
        lines.append(head + " | ".join(
            _fit_cell(getattr(r, n), getattr(r, n + "_err"),
                      bool(r.undetermined) and np.isnan(getattr(r, n)), d)
            for n, d in (("phi_J", 5), ("alpha", 3), (a, 3)))
            + f" | {_pm(r.quality)} / "
            f"{_pm(r.quality_theory)}{' §' if r.at_overlap_limit else ''} |")
    if fits["at_overlap_limit"].any():
        lines += ["", f"§ {OVERLAP_LIMIT_NOTE}."]
    lines += _undetermined_note([(f"{r.quantity} N = {r.n}", r.undetermined)
                                 for r in fits.itertuples()])
    return lines


def _overdamped_section(ds: DataSet, numbers: dict[str, Any], out: Path,
                        files: list[Path], n_bootstrap: int, seed: int) -> list[str]:
    lines = [f"## D = {ds.dim}, overdamped, diameters {ds.mixture} (Olsson & Teitel's model)",
             "", f"Rows: {ds.provenance()}.", ""]
    res = newtonian(ds)
    if "skipped" in res:
        numbers["newtonian"] = res
        return [*lines, f"Skipped: {res['skipped']}.", ""]
    vf = res.pop("fit")
    numbers["newtonian"] = res
    pts = vf.points
    fig, (ax,) = plots.new_figure()
    rows = ds.rows
    for color, rate in zip(plots._colors(rows["rate"].nunique(), "plasma"),
                           sorted(pd.unique(rows["rate"]), reverse=True), strict=True):
        g = rows[rows["rate"] == rate].sort_values("phi")
        ax.errorbar(g["phi"], g["S"] / g["rate"], yerr=g["S_err"] / g["rate"], fmt="o-",
                    color=color, ms=4, capsize=2, lw=0.8, label=rf"$\dot\gamma$ = {rate:.2g}")
    power = vf.models["power"]
    phis = np.linspace(float(rows["phi"].min()), float(pts["phi"].max()), 80)
    ax.plot(phis, power.predict(phis), "k-", lw=1.2,
            label=rf"fit $B(\phi_J-\phi)^{{-\beta}}$, $\beta$ = {power.params['beta']:.3g}")
    ax.set_yscale("log")
    ax.set_xlabel(plots.unit_label(r"volume fraction $\phi$"))
    ax.set_ylabel(plots.unit_label(r"$S/\dot\gamma$", "viscosity"))
    ax.set_title(f"Newtonian viscosity, overdamped, D = {ds.dim}", fontsize=10)
    ax.legend(fontsize=8)
    name = f"{ds.key}-newtonian"
    files += plots.save_figure(fig, out, name, ("png",))
    lines += [f"Points: the rate → 0 plateau of S/γ̇ at {len(pts)} φ "
              f"({', '.join(f'{p:.4g}' for p in pts['phi'])}).", "",
              f"![newtonian viscosity](figures/{name}.png)", "",
              "| model | β | φ_J (or φ_c) | χ²/dof |", "|---|---|---|---|"]
    for key, fitted in res["models"].items():
        lines.append(_model_line(fitted, key))
    collapse = overdamped_collapse(ds, n_bootstrap, seed)
    numbers["collapse"] = collapse
    lines += ["", "Scaling collapse of S, S = |Φ|^y_Φ 𝒮±(γ̇/|Φ|^α) with φ_J free, as Olsson & "
              "Teitel (2007) fitted it; the viscosity exponent is β = α − y_Φ "
              "(`fit_collapse`, bootstrap errors):", "",
              "| fit | φ_J | α | y_Φ | β | quality | φ above φ_J |",
              "|---|---|---|---|---|---|---|"]
    for c in collapse:
        if "skipped" in c:
            lines.append(f"| {c['fit']} | skipped: {c['skipped']} | | | | | |")
            continue
        why = c["undetermined"]
        lines.append(f"| {c['fit']} | {_fit_cell(c['phi_J'], c['phi_J_err'], 'phi_J' in why, 5)}"
                     f" | {_fit_cell(c['alpha'], c['alpha_err'], 'alpha' in why)} | "
                     f"{_fit_cell(c['y_phi'], c['y_phi_err'], 'y_phi' in why)} | "
                     f"{_fit_cell(c['beta'], c['beta_err'], bool({'alpha', 'y_phi'} & set(why)))}"
                     f" | {c['quality']:.3g} | "
                     f"{c['jammed_phis'] if 'phi_J' not in why else '–'} |")
    lines += _undetermined_note([(c["fit"], _why_text(c.get("undetermined", {})))
                                 for c in collapse])
    if any(c.get("jammed_phis", 0) < MIN_PHIS_PER_SIDE for c in collapse):
        lines += ["", f"A fit with fewer than {MIN_PHIS_PER_SIDE} φ above its φ_J has no "
                  "jammed branch to hold φ_J, and its β is no better than the plateau fit's "
                  "(`validation/campaigns/ot-overdamped-2d-above.toml` adds the jammed side)."]
    gap = float(np.mean(OT_PHI_J_LATER)) - float(pts["phi"].max())
    lines += ["", f"Literature: φ_J ≈ {OT_PHI_J_2007} (Olsson & Teitel 2007), later "
              f"{OT_PHI_J_LATER[0]}–{OT_PHI_J_LATER[1]} with β ≈ {OT_BETA_LATER[0]}–"
              f"{OT_BETA_LATER[1]} (the same group). The theory does not fix β for this "
              "dynamics (docs: model, section 12). The plateau points here end "
              f"{gap:.3g} below φ_J ≈ {np.mean(OT_PHI_J_LATER):g}: a β fitted that far from "
              "φ_J is an effective exponent, and the literature's larger values come from "
              "points closer to φ_J, with corrections to scaling.", ""]
    return lines


def _friction_section(sets: list[DataSet], numbers: dict[str, Any], out: Path,
                      files: list[Path]) -> list[str]:
    """Frictional data sets of one dimension: flow curves per mu, the flow-exponent phi_J
    estimate per mu and rate, sliding fractions and spins."""
    from shearjam.analysis.friction import jamming_from_flow_exponent

    dim = sets[0].dim
    lines = [f"## D = {dim}, frictional grains (Cundall-Strack with a Coulomb limit)", ""]
    fig, axes = plots.new_figure(ncols=len(sets), width=4.2, height=3.8)
    rows_out = []
    for ax, ds in zip(axes, sets, strict=True):
        mu = float(ds.rows["mu"].iloc[0])
        lines.append(f"- μ = {mu:g}: {ds.provenance()}.")
        phis = sorted(pd.unique(ds.rows["phi"]))
        sizes = sorted(int(n) for n in pd.unique(ds.rows["n"]))
        markers = dict(zip(sizes, "os^D", strict=False))
        for color, phi in zip(plots._colors(len(phis)), phis, strict=True):
            for n in sizes:  # one curve per size: sizes are not mixed in one line
                g = ds.rows[(ds.rows["phi"] == phi) & (ds.rows["S"] > 0)
                            & (ds.rows["n"] == n)].sort_values("rate")
                if g.empty:
                    continue
                size = f", N = {n}" if len(sizes) > 1 else ""
                ax.errorbar(g["rate"], g["S"], yerr=g["S_err"], fmt=f"{markers.get(n, 'o')}-",
                            ms=3, lw=0.8, color=color, label=f"$\\phi$ = {phi:.4g}{size}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(plots.RATE_LABEL)
        ax.set_ylabel(plots.unit_label("shear stress $S$", "S"))
        ax.set_title(f"$\\mu$ = {mu:g}", fontsize=10)
        ax.legend(fontsize=5, ncol=2)
        for n, rows in ds.rows.groupby("n"):  # one system size at a time
            est = jamming_from_flow_exponent(rows, dim, FLOW_CROSSING)
            for _, r in est.iterrows():
                rows_out.append({"mu": mu, "n": int(n), "rate": float(r["rate"]),
                                 "phi_J": float(r["phi_J"]),
                                 "resolution": float(r["resolution"]),
                                 "phis": int(rows["phi"].nunique()),
                                 "phi_min": float(rows["phi"].min()),
                                 "phi_max": float(rows["phi"].max())})
        spin = (ds.rows["omega_z"] / (-ds.rows["rate"] / 2)) if "omega_z" in ds.rows else None
        if spin is not None and mu > 0:
            lines.append(f"  mean spin / vorticity ⟨ω_z⟩/(−γ̇/2) = {spin.min():.3g} .. "
                         f"{spin.max():.3g}; sliding fraction "
                         f"{ds.rows['sliding_fraction'].min():.2g} .. "
                         f"{ds.rows['sliding_fraction'].max():.2g}.")
    name = f"friction-D{dim}-flow-curves"
    files += plots.save_figure(fig, out, name, ("png",))
    numbers["friction_phi_j"] = rows_out
    lines += ["", f"![flow curves](figures/{name}.png)", "",
              f"φ_J estimate: the lowest φ at which the flow exponent d ln S / d ln γ̇ between "
              f"neighbouring rates falls through {FLOW_CROSSING:g} (linear interpolation in φ;"
              " `shearjam.analysis.friction`), ± half the φ step it was interpolated in (the "
              "grid's resolution). A finite-rate estimate: it approaches φ_J from above as the "
              "rates go down.", "",
              "| μ | N | rate (geometric mean of the pair) | φ_J estimate | φ range |",
              "|---|---|---|---|---|"]
    for r in rows_out:
        estimate = (_pm(r["phi_J"], r["resolution"], 3) if np.isfinite(r["phi_J"])
                    else "no crossing in range")
        lines.append(f"| {r['mu']:g} | {r['n']} | {r['rate']:.3g} | {estimate} | "
                     f"{r['phi_min']:.4g} .. {r['phi_max']:.4g} ({r['phis']} φ) |")
    lines += ["", f"Literature (2D, μ of order one): φ_J ≈ {PHI_J_FRICTION_2D[0]}–"
              f"{PHI_J_FRICTION_2D[1]}, well below the frictionless {PHI_J[2]}.", ""]
    return lines


#: a Markdown image not yet inside a link: ![alt](path){ attributes }
_BARE_IMAGE = re.compile(r"(?<!\[)!\[([^\]]*)\]\(([^)\s]+)\)(\{[^}]*\})?")


def linked_figures(page: str) -> str:
    """Every image of the page a link to its full-size file (thumbnails at a third of the
    page width are unreadable otherwise)."""
    return _BARE_IMAGE.sub(lambda m: f"[![{m[1]}]({m[2]}){m[3] or ''}]({m[2]})", page)


def _errors_by(rows: pd.DataFrame) -> str:
    """'errors recomputed by V' (or 'errors of k of n rows ...') where the rows' errors were
    recomputed from their time series (column ``errors_by``); '' where none were."""
    by = rows["errors_by"].dropna() if "errors_by" in rows else pd.Series(dtype=object)
    if not len(by):
        return ""
    which = "errors" if len(by) == len(rows) else f"errors of {len(by)} of {len(rows)} rows"
    return f"{which} recomputed by {_versions(pd.unique(by))}"


def _versions(values: Any) -> str:
    """Versions in a line: a release with several development builds once, with their count
    (each row records its own build in the tables)."""
    builds: dict[str, set[str]] = {}
    for v in map(str, values):
        builds.setdefault(v.split("+")[0], set()).add(v)
    return ", ".join(next(iter(b)) if len(b) == 1 else f"{release} ({len(b)} builds)"
                     for release, b in sorted(builds.items()))


def _short_table_names(names: Any) -> list[str]:
    """Validation tables by their campaign number (``v01-p01-2d-lin-N1000-fast``: p01), as in
    the table list at the top of the report; other names as they are."""
    return sorted({m.group(1) if (m := re.match(r"v\d+-(p\d+)-", str(n))) else str(n)
                   for n in names})


def _continues(table: pd.DataFrame) -> bool:
    """Whether a ramp's stage 0 continued another run (``--from``) rather than a fresh
    packing: its origin is recorded, or (tables of older versions) its strain offset is not 0."""
    first = table.sort_values("stage").iloc[0]
    origin = first.get("origin")
    return (isinstance(origin, str) and bool(origin)) or float(first.get("strain0") or 0.0) != 0.0


def _ramp_section(folder: Path, numbers: dict[str, Any], out: Path,
                  files: list[Path]) -> list[str]:
    """Every rate-ramp table (``ramp.flow_table``, one .csv per ramp) in ``folder``: its flow
    curve down and back up, and the hysteresis test rate by rate; with its strain trace
    (``ramp.strain_trace``) where ``folder/traces/<same name>.csv`` holds one."""
    from shearjam.ramp import hysteresis, pooled_hysteresis

    tables = sorted(folder.glob("*.csv"))
    if not tables:
        return []
    lines = ["## Rate ramps: flow curves down and back up", "",
             f"Each table in `{folder.as_posix()}` is one `shearjam ramp`: one system sheared "
             "at a sequence of rates, each stage continuing the state the last one left. "
             "z = (S_up − S_down)/σ compares the two branches at a rate visited on both: "
             "|z| of order 1 for a continuous flow curve, large for a hysteresis loop; where "
             "a stage's blocking errors did not converge, its error is too small and |z| "
             "overstated. "
             "The band in the figures spans 5-95 % of the record-by-record S of each stage.",
             ""]
    groups: dict[str, list[tuple[str, pd.DataFrame, str]]] = {}
    for path in tables:
        table = pd.read_csv(path)
        if table.empty:
            continue
        cfg = json.loads(table["config"].iloc[0])
        name = cfg.get("contact_law", "power_law")
        law = (f"{name}, μ = {cfg['mu']:g}" if model.has_rotations(name)
               else "frictionless")
        head = (f"D = {cfg['dim']}, N = {cfg['n']}, φ = {cfg['phi']:g}, {law}, "
                f"seed {cfg['seed']}")
        name = f"ramp-{path.stem}"
        shown = []
        if len(table) > 1:  # one stage is one point: no curve to draw
            files += plots.save_figure(plots.flow_curve_figure(table, f"Rate ramp: {head}"),
                                       out, name, ("png",))
            shown.append(f"![flow curve](figures/{name}.png)")
        trace_path = folder / "traces" / path.name
        if trace_path.is_file():
            files += plots.save_figure(plots.strain_trace_figure(
                pd.read_csv(trace_path), f"Rate ramp along the strain: {head}"), out,
                f"{name}-trace", ("png",))
            shown.append(f"![strain trace](figures/{name}-trace.png)")
        figures = "\n\n".join(shown) if shown else "(no figure: one stage, no trace table)"
        loop = hysteresis(table)
        numbers[path.stem] = {"config": cfg, "stages": len(table),
                              "hysteresis": loop.to_dict(orient="records")}
        by = _errors_by(table)
        lines += [f"### `{path.stem}`: {head}", "",
                  f"{len(table)} stages, rates {' → '.join(f'{r:g}' for r in table['rate'])}"
                  f" (shearjam {', '.join(sorted(set(table['version'].astype(str))))}"
                  f"{'; ' + by if by else ''}).", "", figures, ""]
        if _continues(table):
            origin = table["origin"].iloc[0] if "origin" in table else None
            lines += ["Stage 0 continues the end state of another run"
                      + (f" (`{Path(str(origin)).parent.name}/{Path(str(origin)).name}`)"
                         if isinstance(origin, str) else "")
                      + f", whose strain offset was γ₀ = {table['strain0'].iloc[0]:.4g}.", ""]
        if loop.empty:
            lines += ["| stage | rate | S | S 5-95 % of the records | Z | second half − first "
                      "half (z) | errors converged |", "|---|---|---|---|---|---|---|"]
            for _, r in table.iterrows():
                halves = r.get("S_halves_z")
                lines.append(f"| {int(r['stage'])} | {r['rate']:.3g} | {_pm(r['S'], r['S_err'])}"
                             f" | {r['S_q05']:.2g} .. {r['S_q95']:.2g} | {_pm(r['Z'], r['Z_err'])}"
                             f" | {'' if pd.isna(halves) else f'{halves:+.1f}'} | "
                             f"{'yes' if r.get('errors_converged') else 'no'} |")
            lines.append("")
            continue
        lines += ["| rate | S down | S up | up/down | z | errors converged | S 5-95 % (down) |",
                  "|---|---|---|---|---|---|---|"]
        for row in loop.itertuples():
            down = table[table["stage"] == row.down_stage].iloc[0]
            lines.append(f"| {row.rate:.3g} | {_pm(row.down, row.down_err)} | "
                         f"{_pm(row.up, row.up_err)} | {row.ratio:.3g} | {row.z:+.1f} | "
                         f"{'yes' if row.converged else 'no'} | "
                         f"{down['S_q05']:.2g} .. {down['S_q95']:.2g} |")
        lines.append("")
        if _continues(table):
            continue
        # ramps from fresh packings of one protocol pool over their seeds
        protocol = json.dumps({k: v for k, v in cfg.items() if k != "seed"} | {
            "rates": list(table["rate"])}, sort_keys=True)
        groups.setdefault(protocol, []).append((path.stem, table, head))
    for members in groups.values():
        if len(members) < 2:
            continue
        pooled = pooled_hysteresis([t for _, t, _ in members])
        names = ", ".join(f"`{name}`" for name, _, _ in members)
        key = "+".join(name for name, _, _ in members)
        numbers[key] = {"pooled": pooled.to_dict(orient="records")}
        lines += [f"### Pooled over {len(members)} seeds: {names}", "",
                  "The same protocol from independent packings; the error of the paired "
                  "difference S_up − S_down is the standard error of its mean over the seeds, "
                  "or the one the blocking errors give where that is larger (few seeds can "
                  "agree by chance).", "",
                  "| rate | ramps | S down | S up | up − down | z |", "|---|---|---|---|---|---|"]
        for row in pooled.itertuples():
            lines.append(f"| {row.rate:.3g} | {row.ramps} | {row.down:.3g} | {row.up:.3g} | "
                         f"{_pm(row.diff, row.diff_err)} | {row.z:+.1f} |")
        lines.append("")
    return lines


#: what a section job returns: its lines of the page, its numbers, the files it wrote
_Section = tuple[list[str], dict[str, Any], list[Path]]


def _dataset_section(ds: DataSet, figdir: Path, n_bootstrap: int, seed: int) -> _Section:
    """The section of one frictionless data set."""
    entry: dict[str, Any] = {"provenance": ds.provenance()}
    files: list[Path] = []
    if ds.paper_model:
        ref_n = reference_n(ds.rows)
        main = replace(ds, rows=ds.rows[ds.rows["n"] == ref_n].reset_index(drop=True))
        by_size = rate_exponents_by_size(ds)
        others = {n: fits for n, fits in by_size.items() if n != ref_n}
        lines = _inertial_section(main, figdir, n_bootstrap, seed, entry, files, others)
        lines += _seed_section(main, entry)
        lines += _stationarity_section(ds, entry)
        if ds.rows["n"].nunique() > 1:
            lines += _finite_size_section(ds, finite_size_table(ds.rows, ref_n), figdir,
                                          entry, files, by_size, n_bootstrap, seed)
    elif THEORY_CLASS[ds.dynamics] == "overdamped":
        lines = _overdamped_section(ds, entry, figdir, files, n_bootstrap, seed)
    else:
        lines = [f"## {ds.title}", "", f"Rows: {ds.provenance()}. No analysis: the paper's "
                 "φ_J is known only for its own mixture.", ""]
    return lines, entry, files


def _friction_job(sets: list[DataSet], figdir: Path) -> _Section:
    """The section of the frictional data sets of one dimension."""
    entry: dict[str, Any] = {"provenance": [ds.provenance() for ds in sets]}
    files: list[Path] = []
    return _friction_section(sets, entry, figdir, files), entry, files


def _ramp_job(folder: Path, figdir: Path) -> _Section:
    """The section of the rate ramps in ``folder``."""
    entry: dict[str, Any] = {}
    files: list[Path] = []
    return _ramp_section(folder, entry, figdir, files), entry, files


def _run_jobs(jobs: list[tuple[str, str, Callable[..., _Section], tuple]],
              workers: int) -> list[_Section]:
    """Each job's section, in the order of ``jobs``; on up to ``workers`` processes."""
    if workers <= 1 or len(jobs) <= 1:
        return [function(*args) for _, _, function, args in jobs]
    from concurrent.futures import ProcessPoolExecutor

    def weight(job: tuple) -> float:
        # the largest first, so that no big section is left to run alone at the end; the
        # ramps (many figures) count as the largest
        group, _, _, args = job
        if group == "ramps":
            return float("inf")
        sets = args[0] if isinstance(args[0], list) else [args[0]]
        return float(sum(len(ds.rows) for ds in sets))

    order = sorted(range(len(jobs)), key=lambda i: -weight(jobs[i]))
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        futures = {i: pool.submit(jobs[i][2], *jobs[i][3]) for i in order}
        return [futures[i].result() for i in range(len(jobs))]


def build_report(results: str | Path, out: str | Path, n_bootstrap: int = 100,
                 seed: int = 0, ramps: str | Path | None = None, workers: int = 1,
                 jam: str | Path | None = None) -> Report:
    """Analyse every table in ``results`` and write the report into ``out``.

    out/report.md (the page; figures referenced as figures/<name>.png), out/report.json,
    out/figures/*.png, out/figures/<data set>-fit_window.csv. n_bootstrap: bootstrap replicas
    per collapse fit (the errors' precision; the run time grows with it). ramps: a folder of
    rate-ramp tables (``shearjam ramp``'s flowcurve.csv, one per ramp), reported in a
    section of their own; None or a missing folder leaves the section out. workers: processes
    that build the sections side by side (the page is the same for any number). jam: a folder
    of packing tables (``shearjam jam``'s packings.csv, one per study), the isotropic jamming
    points of the section "What the data can claim" (``analysis.claims``); None or a missing
    folder: that section holds phi_J at the paper's values.
    """
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    if n_bootstrap < 2:
        raise ConfigError(f"n_bootstrap must be >= 2 (errors need two replicas), got "
                          f"{n_bootstrap}")
    t0 = time.perf_counter()
    df = load_results(results)
    out = Path(out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    numbers: dict[str, Any] = {"shearjam_version": __version__, "n_bootstrap": n_bootstrap,
                               "seed": seed, "datasets": {}}
    campaigns = df.groupby("campaign").agg(rows=("phi", "size"), dim=("dim", "first"),
                                           rate_min=("rate", "min"), rate_max=("rate", "max"))
    lines = ["# Validation report", "",
             f"Made by `shearjam report` (shearjam {__version__}) from the {len(df)} rows of "
             f"{len(campaigns)} committed result tables in `validation/results/`; bootstrap "
             f"replicas per fit: {n_bootstrap}. Do not edit: rerun the command.", "",
             *(["A fit error from this many replicas is itself uncertain: by "
                f"{100 / math.sqrt(2 * (n_bootstrap - 1)):.0f} % for normally distributed "
                "replicas, and about twice that where some replicas land in another φ_J gap "
                "(heavy tails, seen in the 2D collapse fits). Read σ distances to that "
                "precision, or rerun with a larger `--bootstrap` where one matters.", ""]
               if n_bootstrap > 1 else []),
             "| table | rows | D | rates |", "|---|---|---|---|"]
    for name, c in campaigns.iterrows():
        lines.append(f"| `{name}` | {int(c['rows'])} | {int(c['dim'])} | {c['rate_min']:.2g} .. "
                     f"{c['rate_max']:.2g} |")
    lines.append("")
    datasets = split_datasets(df)
    # one job per section, each returning its lines, numbers and files: independent, so
    # they run in parallel, and are put together in this order whatever order they end in
    jobs: list[tuple[str, str, Callable[..., _Section], tuple]] = []
    paper_sets = [ds for ds in datasets if ds.paper_model]
    if paper_sets:
        jam_dir = Path(jam) if jam is not None and Path(jam).is_dir() else None
        jobs.append(("claims", "", claims_job,
                     (paper_sets, jam_dir, PAPER_WINDOW, figdir, n_bootstrap, seed)))
    frictional: dict[int, list[DataSet]] = {}
    for ds in datasets:
        if ds.law != FRICTIONLESS:
            frictional.setdefault(ds.dim, []).append(ds)
        else:
            jobs.append(("datasets", ds.key, _dataset_section, (ds, figdir, n_bootstrap, seed)))
    for dim, sets in sorted(frictional.items()):
        jobs.append(("datasets", f"friction-D{dim}", _friction_job, (sets, figdir)))
    if ramps is not None and Path(ramps).is_dir():
        jobs.append(("ramps", "", _ramp_job, (Path(ramps), figdir)))
    sections = _run_jobs(jobs, workers)
    lines += _glance_lines([(args[0], entry) for (_, _, _, args), (_, entry, _)
                            in zip(jobs, sections, strict=True)
                            if isinstance(args[0], DataSet)])
    for (group, key, _, _), (section, entry, made) in zip(jobs, sections, strict=True):
        lines += section
        files += made
        if group == "datasets":
            numbers["datasets"][key] = entry
        else:
            numbers[group] = entry
    missing = [f"D = {d}" for d in (2, 3, 4)
               if not any(ds.paper_model and ds.dim == d for ds in datasets)]
    if missing:
        lines += ["## Not yet in the tables", "",
                  f"No rows of the paper's model for {', '.join(missing)} yet; their campaigns "
                  "are in `validation/campaigns/` and run in priority order.", ""]
    numbers["headline"] = headline(numbers)
    numbers["headline"]["hatano"] = {**HATANO, "alpha_T": HATANO["x_phi"] / HATANO["x_gamma"],
                                     "alpha_S": HATANO["y_phi"] / HATANO["y_gamma"]}
    numbers["headline"]["beta_vot"] = {"beta": BETA_VOT[0], "err": BETA_VOT[1]}
    for ds in paper_sets:  # the budget's distance from Hatano's exponents (linear springs)
        budget = numbers["headline"].get(_headline_label(ds.key), {}).get("budget", {})
        for name, value in hatano_for(ds.delta).items():
            row = budget.get(name)
            if row and row.get("total"):
                row["hatano"] = value
                row["hatano_distance"] = (row["value"] - value) / row["total"]
    seconds = time.perf_counter() - t0
    numbers["seconds"] = seconds
    page = linked_figures("\n".join(lines))
    # the numbers, then the page that quotes them: each whole or not at all
    atomic_write_text(out / "report.json", json.dumps(to_jsonable(numbers), indent=1,
                                                      allow_nan=False))
    atomic_write_text(out / "report.md", page)
    files += [out / "report.md", out / "report.json"]
    # a figure an earlier build made and this one did not (a fit now skipped) would stay
    # beside the page and look current
    made = {f.resolve() for f in files}
    for old in [*figdir.glob("*.png"), *figdir.glob("*-fit_window.csv")]:
        if old.resolve() not in made:
            old.unlink()
    return Report(page, numbers, files, seconds)
