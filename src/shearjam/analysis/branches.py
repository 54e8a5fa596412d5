"""The limiting branches of the flow curves at one phi_J, and the paper's six relations
tested on them.

As gammadot -> 0 each observable Q in (T, S, omega) reaches a power law in |Phi| on either side
of phi_J (Otsuki & Hayakawa 2009, eqs. (5)-(7)), and at phi_J a power law in gammadot:

=================  ==========================  ============================  ===========
branch             quantity                    law                           theory, D=1
=================  ==========================  ============================  ===========
``S_yield``        S above phi_J               Phi^(y_Phi)                   1
``T_jammed``       T / gammadot above phi_J    Phi^(x_Phi - x_Phi/x_gamma)   1/2
``omega_jammed``   omega above phi_J           Phi^(z_Phi)                   1/2
``S_bagnold``      S / gammadot^2 below        |Phi|^(y_Phi (1 - 2/y_gamma)) -4
``T_bagnold``      T / gammadot^2 below        |Phi|^(x_Phi (1 - 2/x_gamma)) -2
``omega_bagnold``  omega / gammadot below      |Phi|^(z_Phi (1 - 1/z_gamma)) -2
``T_critical``     T at phi_J                  gammadot^(x_gamma)            6/5
``S_critical``     S at phi_J                  gammadot^(y_gamma)            2/5
``omega_critical`` omega at phi_J              gammadot^(z_gamma)            1/5
=================  ==========================  ============================  ===========

Each branch is fitted at a phi_J given from outside (the same for all of them), on the point
of each phi at the lowest rate, kept only where the next rate up agrees with it within three
combined errors (the plateau is reached; a phi with one rate shows no plateau); a weighted
straight line in log-log, its error scaled up by sqrt(chi2/dof) where that exceeds one. A
branch with fewer than three phi on its plateau is not determined. Pass the rows of the rates
to use (the critical branches take every rate at phi_J).

The six relations (eqs. (8)-(13) of the paper) in terms of these branch exponents: three
follow from omega = gammadot S / (n T) alone (they test the data's consistency, not the
physics), the other three are the physics: the yield stress ~ Phi^Delta (y_p), the jammed
omega ~ Phi^(Delta/2) (z_p) and the Bagnold-side mean free path (bag, eq. (13)).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from shearjam.analysis.theory import Exponents
from shearjam.jsonable import to_jsonable

#: branch -> (quantity, side "+"/"-"/"0", power n of gammadot divided out)
BRANCHES: dict[str, tuple[str, str, int]] = {
    "S_yield": ("S", "+", 0), "T_jammed": ("T", "+", 1), "omega_jammed": ("omega", "+", 0),
    "S_bagnold": ("S", "-", 2), "T_bagnold": ("T", "-", 2),
    "omega_bagnold": ("omega", "-", 1),
    "T_critical": ("T", "0", 0), "S_critical": ("S", "0", 0), "omega_critical": ("omega", "0", 0),
}
MIN_PHIS = 3
#: two phi within this of phi_J count as "at phi_J" for the critical branches
AT_PHI_J = 2e-4


def branch_theory(exps: Exponents) -> dict[str, float]:
    """The theory's exponent of each branch."""
    e = exps
    return {"S_yield": e.y_phi, "T_jammed": e.x_phi - e.x_phi / e.x_gamma,
            "omega_jammed": e.z_phi, "S_bagnold": e.y_phi * (1 - 2 / e.y_gamma),
            "T_bagnold": e.x_phi * (1 - 2 / e.x_gamma),
            "omega_bagnold": e.z_phi * (1 - 1 / e.z_gamma),
            "T_critical": e.x_gamma, "S_critical": e.y_gamma, "omega_critical": e.z_gamma}


@dataclass
class BranchFit:
    """One branch: exponent +- error (NaN when not determined, with the reason), the phi or
    rates used, chi2/dof of the line, the theory's exponent and the distance in errors."""

    name: str
    exponent: float = math.nan
    error: float = math.nan
    points: int = 0
    off_plateau: int = 0
    chi2_dof: float = math.nan
    theory: float = math.nan
    determined: bool = False
    reason: str | None = None

    @property
    def distance(self) -> float | None:
        if not self.determined or not self.error > 0:
            return None
        return (self.exponent - self.theory) / self.error

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({**asdict(self), "distance": self.distance})


def _line(x: np.ndarray, y: np.ndarray, sy: np.ndarray) -> tuple[float, float, float]:
    """Weighted straight line y = c + e x: (e, error of e scaled by sqrt(chi2/dof) >= 1,
    chi2/dof)."""
    w = 1.0 / sy**2
    design = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(design.T @ (design * w[:, None]))
    coef = cov @ (design.T @ (w * y))
    dof = max(len(x) - 2, 1)
    chi2 = float(np.sum(w * (y - design @ coef) ** 2)) / dof
    return float(coef[1]), float(math.sqrt(cov[1, 1] * max(chi2, 1.0))), chi2


def _log_values(rows: pd.DataFrame, quantity: str, power: int) -> tuple[np.ndarray, np.ndarray]:
    q = rows[quantity].to_numpy(float)
    err = rows[f"{quantity}_err"].to_numpy(float) if f"{quantity}_err" in rows else 0.03 * q
    return np.log(q / rows["rate"].to_numpy(float) ** power), np.maximum(err / q, 1e-3)


def fit_branch(rows: pd.DataFrame, name: str, phi_j: float, theory: float = math.nan
               ) -> BranchFit:
    """Fit one branch of ``BRANCHES`` on one data set's rows (one D, Delta, mixture) at
    ``phi_j``; several rows of the same (phi, rate) (seeds) are averaged, weighted."""
    quantity, side, power = BRANCHES[name]
    fit = BranchFit(name, theory=theory)
    if quantity not in rows or rows[quantity].isna().all():
        fit.reason = f"no {quantity} column"
        return fit
    data = _averaged(rows[rows[quantity] > 0], quantity)
    if side == "0":
        at = data[(data["phi"] - phi_j).abs() <= AT_PHI_J]
        if at["phi"].nunique() != 1:
            fit.reason = (f"{at['phi'].nunique()} volume fractions within {AT_PHI_J:g} of "
                          f"phi_J = {phi_j:.5f}; the critical branch needs one")
            return fit
        if len(at) < MIN_PHIS:
            fit.reason = f"{len(at)} rates at phi_J; the fit needs {MIN_PHIS}"
            return fit
        y, sy = _log_values(at, quantity, 0)
        fit.exponent, fit.error, fit.chi2_dof = _line(np.log(at["rate"].to_numpy(float)), y, sy)
        fit.points, fit.determined = len(at), True
        return fit
    Phi = data["phi"] - phi_j
    branch = data[(Phi > AT_PHI_J) if side == "+" else (Phi < -AT_PHI_J)]
    xs, ys, sys_ = [], [], []
    for phi, group in branch.groupby("phi"):
        group = group.sort_values("rate")
        y, sy = _log_values(group, quantity, power)
        # one rate cannot show that the limit is reached
        if len(group) < 2 or abs(y[0] - y[1]) > 3 * math.hypot(sy[0], sy[1]):
            fit.off_plateau += 1
            continue
        xs.append(math.log(abs(phi - phi_j)))
        ys.append(y[0])
        sys_.append(sy[0])
    if len(xs) < MIN_PHIS:
        fit.reason = (f"{len(xs)} volume fractions on their limiting plateau "
                      f"({fit.off_plateau} not yet at the lowest rate); the fit needs "
                      f"{MIN_PHIS}")
        return fit
    fit.exponent, fit.error, fit.chi2_dof = _line(np.array(xs), np.array(ys), np.array(sys_))
    fit.points, fit.determined = len(xs), True
    return fit


def _averaged(rows: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """One row per (phi, rate): the weighted mean of the seeds and its error."""
    err_col = f"{quantity}_err"
    out = []
    for (phi, rate), g in rows.groupby(["phi", "rate"]):
        q = g[quantity].to_numpy(float)
        e = g[err_col].to_numpy(float) if err_col in g else 0.03 * q
        w = 1.0 / np.maximum(e, 1e-300) ** 2
        out.append({"phi": phi, "rate": rate, quantity: float(np.sum(w * q) / np.sum(w)),
                    err_col: float(1.0 / math.sqrt(np.sum(w)))})
    return pd.DataFrame(out, columns=["phi", "rate", quantity, err_col])


def fit_branches(rows: pd.DataFrame, phi_j: float, exps: Exponents) -> dict[str, BranchFit]:
    """Every branch at the same phi_J."""
    theory = branch_theory(exps)
    return {name: fit_branch(rows, name, phi_j, theory[name]) for name in BRANCHES}


@dataclass
class Relation:
    """One of the paper's six relations in branch exponents: left - right, its error, and
    whether it follows from the definition of omega alone (``identity``)."""

    name: str
    equation: str
    difference: float
    error: float
    identity: bool
    missing: str | None = None

    @property
    def holds(self) -> bool | None:
        """Within three errors (None when a branch it needs is not determined)."""
        if self.missing is not None:
            return None
        return abs(self.difference) <= 3 * self.error

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({**asdict(self), "holds": self.holds})


def relations_table(fits: dict[str, BranchFit], delta: float) -> list[Relation]:
    """The paper's six relations, each as (left - right) of the measured branch exponents."""
    def diff(name: str, equation: str, terms: dict[str, float], const: float,
             identity: bool) -> Relation:
        undetermined = [b for b in terms if not fits[b].determined]
        if undetermined:
            return Relation(name, equation, math.nan, math.nan, identity,
                            "not determined: " + ", ".join(undetermined))
        value = sum(c * fits[b].exponent for b, c in terms.items()) + const
        error = math.sqrt(sum((c * fits[b].error) ** 2 for b, c in terms.items()))
        return Relation(name, equation, value, error, identity)

    return [
        diff("z_phi (8)", "omega_jammed = S_yield - T_jammed",
             {"omega_jammed": 1, "S_yield": -1, "T_jammed": 1}, 0.0, True),
        diff("zyx (9)", "omega_bagnold = S_bagnold - T_bagnold",
             {"omega_bagnold": 1, "S_bagnold": -1, "T_bagnold": 1}, 0.0, True),
        diff("z_g (10)", "z_gamma = y_gamma - x_gamma + 1",
             {"omega_critical": 1, "S_critical": -1, "T_critical": 1}, -1.0, True),
        diff("y_p (11)", f"S_yield = Delta = {delta:g}", {"S_yield": 1}, -delta, False),
        diff("z_p (12)", f"omega_jammed = Delta/2 = {delta / 2:g}", {"omega_jammed": 1},
             -delta / 2, False),
        diff("bag (13)", "omega_bagnold = T_bagnold / 2 - 1",
             {"omega_bagnold": 1, "T_bagnold": -0.5}, 1.0, False),
    ]


@dataclass
class ContactFit:
    """Z_nr - 2D = c (phi - phi_J)^(1/2) on the jammed side (O'Hern et al. 2003): phi_J and
    c with their errors (NaN when not determined, with the reason), the phi used, chi2/dof."""

    phi_j: float = math.nan
    phi_j_err: float = math.nan
    amplitude: float = math.nan
    amplitude_err: float = math.nan
    points: int = 0
    chi2_dof: float = math.nan
    determined: bool = False
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(asdict(self))

    def text(self) -> str:
        if not self.determined:
            return f"phi_J from Z_nr: not determined ({self.reason})"
        return (f"phi_J from Z_nr = {self.phi_j:.5f} ± {self.phi_j_err:.5f} "
                f"(c = {self.amplitude:.2f} ± {self.amplitude_err:.2f}, {self.points} phi, "
                f"chi2/dof {self.chi2_dof:.2f})")


def fit_contact_number(rows: pd.DataFrame, dim: int) -> ContactFit:
    """phi_J from the rattler-free coordination number at the lowest rate of each phi: the
    excess over the isostatic 2D grows as (phi - phi_J)^(1/2) above jamming. Uses the phi
    whose Z_nr exceeds 2D (jammed at that rate); phi_J is searched below the smallest of them
    and above the largest phi whose Z_nr is below 2D."""
    from scipy.optimize import curve_fit

    fit = ContactFit()
    if "Z_nr" not in rows or rows["Z_nr"].isna().all():
        fit.reason = "no rattler-free Z_nr in these rows (exclude_rattlers was off)"
        return fit
    data = _averaged(rows[rows["Z_nr"].notna()].rename(columns={"Z_nr": "Znr"}).assign(
        Znr_err=lambda d: d["Z_nr_err"] if "Z_nr_err" in d else 0.01), "Znr")
    lowest = data.sort_values("rate").groupby("phi", as_index=False).first()
    iso = 2.0 * dim
    above = lowest[lowest["Znr"] > iso]
    below = lowest[lowest["Znr"] <= iso]
    if len(above) < MIN_PHIS:
        fit.reason = (f"{len(above)} volume fractions with Z_nr above 2D = {iso:g} at their "
                      f"lowest rate; the fit needs {MIN_PHIS}")
        return fit
    phi = above["phi"].to_numpy(float)
    z = above["Znr"].to_numpy(float)
    err = np.maximum(above["Znr_err"].to_numpy(float), 1e-4)
    lo = float(below["phi"].max()) if len(below) else float(phi.min()) - 0.05
    hi = float(phi.min())

    def model(p: np.ndarray, pj: float, c: float) -> np.ndarray:
        return iso + c * np.sqrt(np.clip(p - pj, 0.0, None))

    try:
        popt, pcov = curve_fit(model, phi, z, p0=[0.5 * (lo + hi), 3.0], sigma=err,
                               absolute_sigma=True, bounds=([lo, 0.0], [hi, 100.0]))
    except (RuntimeError, ValueError) as exc:
        fit.reason = f"the fit did not converge ({exc})"
        return fit
    resid = (z - model(phi, *popt)) / err
    dof = max(len(phi) - 2, 1)
    chi2 = float(np.sum(resid**2)) / dof
    perr = np.sqrt(np.diag(pcov) * max(chi2, 1.0))
    fit.points, fit.chi2_dof = len(phi), chi2
    span = hi - lo
    if min(popt[0] - lo, hi - popt[0]) <= 1e-6 * span:
        fit.reason = f"phi_J at the end of its range {lo:.5g} .. {hi:.5g}"
        return fit
    if not np.isfinite(perr[0]) or perr[0] >= span / math.sqrt(12):
        fit.reason = f"its error spans its whole range {lo:.5g} .. {hi:.5g}"
        return fit
    fit.phi_j, fit.amplitude = float(popt[0]), float(popt[1])
    fit.phi_j_err, fit.amplitude_err = float(perr[0]), float(perr[1])
    fit.determined = True
    return fit
