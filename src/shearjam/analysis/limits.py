"""The numbers behind the report's figures of the flow curves' limits, computed apart from
their rendering (``analysis.plots`` draws them):

- ``fig2b``: the paper's Fig. 2(b). The Bagnold plateaus S/gammadot^2 against phi, fitted with
  C / (phi_c - phi) at the phi_c = 0.835 the paper quotes for the earlier reading of the 2D
  viscosity (a divergence below jamming), against B |phi_J - phi|^-4 with phi_J at the
  paper's value (the divergence at jamming). Each fit has one free amplitude; the inverse
  law is fitted to the points below its phi_c only (it is negative beyond), and the points
  with phi >= phi_c, whose viscosity is finite, are counted: they are the paper's argument.
- ``local_rate_exponents``: d ln S / d ln gammadot between neighbouring rates at each phi
  (seeds averaged): 2 on the Bagnold branch, 0 on the yield-stress branch, y_gamma = 2/5 at
  phi_J in the theory.
- ``yield_and_friction``: the yield stress S_Y (the rate -> 0 plateau of S above phi_J, as
  ``branches.fit_branch`` finds it) against Phi, with the branch fit at the same phi_J, and
  the macroscopic friction S/P against Phi at each rate.
- ``bagnold_beta_by_size``: the effective Bagnold exponent between neighbouring plateau
  points, -d ln(S/gammadot^2) / d ln|Phi|, for each system size and each phi_J given.

Each returns a dataclass with ``to_dict`` (JSON numbers for report.json). All quantities are
in the simulation units of docs/model.md (m = sigma0 = eta = k = 1); exponents, S/P and phi
are dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from shearjam.analysis.branches import AT_PHI_J, _averaged, fit_branch
from shearjam.analysis.collapse import (
    PLATEAU_MAX_REL_ERR,
    PLATEAU_RTOL,
    InsufficientDataError,
    ModelFit,
    _fit_model,
    _plateau_points,
)
from shearjam.jsonable import to_jsonable

#: the paper's phi_c of the inverse law C / (phi_c - phi) in 2D (its Fig. 2(b))
PAPER_PHI_C: dict[int, float] = {2: 0.835}
#: the Bagnold exponent of the paper's theory (every Delta)
BETA_THEORY = 4.0


def bagnold_points(rows: pd.DataFrame, dim: int, phi_j: float) -> pd.DataFrame:
    """Every phi below phi_j with its rate -> 0 plateau of S/gammadot^2, as ``fit_viscosity``
    selects them (columns of ``collapse.PLATEAU_COLUMNS``; on_plateau says which count)."""
    return _plateau_points(rows, dim, "S", False, phi_j, None, PLATEAU_RTOL, 2, 1e-3,
                           lambda g: g["S"].to_numpy(float) / g["rate"].to_numpy(float) ** 2,
                           PLATEAU_MAX_REL_ERR)


# --- Fig. 2(b) ---------------------------------------------------------------------------------

@dataclass
class Fig2b:
    """The paper's Fig. 2(b) on one data set. points: the plateau values (phi, value, err,
    rate); phi_c, phi_c_source: the inverse law's divergence and where it comes from; inverse:
    C / (phi_c - phi) with phi_c fixed, on the points below phi_c; power: B |phi_J - phi|^-4
    with phi_J and beta fixed, on every point; n_beyond_phi_c: plateau points at phi >= phi_c
    (finite, where the inverse law diverges); rows_beyond_phi_c: rows of any rate with
    phi_c <= phi < phi_J and S > 0."""

    dim: int
    phi_j: float
    phi_c: float
    phi_c_source: str
    points: pd.DataFrame
    inverse: ModelFit | None
    power: ModelFit
    n_beyond_phi_c: int
    rows_beyond_phi_c: int
    inverse_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({
            "dim": self.dim, "phi_J": self.phi_j, "phi_c": self.phi_c,
            "phi_c_source": self.phi_c_source,
            "points": self.points.to_dict(orient="list"),
            "inverse": self.inverse.to_dict() if self.inverse is not None else None,
            "inverse_reason": self.inverse_reason,
            "power": self.power.to_dict(),
            "n_beyond_phi_c": self.n_beyond_phi_c, "rows_beyond_phi_c": self.rows_beyond_phi_c,
        })


def fig2b(rows: pd.DataFrame, dim: int, phi_j: float, phi_c: float | None = None,
          beta: float = BETA_THEORY) -> Fig2b:
    """The inverse law at the paper's phi_c (``PAPER_PHI_C``; pass ``phi_c`` where the paper
    gives none) against the power law with exponent ``beta`` diverging at ``phi_j``; both on
    the rate -> 0 plateaus of S/gammadot^2 below phi_j. Raises InsufficientDataError with
    fewer than 3 plateau points."""
    if phi_c is None:
        if dim not in PAPER_PHI_C:
            raise InsufficientDataError(f"no phi_c of the paper for D = {dim}; pass phi_c")
        phi_c, source = PAPER_PHI_C[dim], "the paper's value"
    else:
        source = "given"
    pts = bagnold_points(rows, dim, phi_j)
    pts = pts[pts["on_plateau"].astype(bool)].drop(columns=["on_plateau", "reason"])
    pts = pts.sort_values("phi").reset_index(drop=True)
    if len(pts) < 3:
        raise InsufficientDataError(f"Fig. 2(b) needs >= 3 Bagnold plateaus below phi_J; "
                                    f"found {len(pts)}")
    phi, y = pts["phi"].to_numpy(float), pts["value"].to_numpy(float)
    dlog = pts["err"].to_numpy(float) / y
    b0 = float(np.median(y * (phi_j - phi) ** beta))
    power = _fit_model("power", phi, y, dlog, {"B": b0, "beta": beta, "phi_J": phi_j},
                       {"phi_J": phi_j, "beta": beta}, {}, {"beta": beta})
    below = phi < phi_c
    inverse, reason = None, ""
    if below.sum() >= 2:
        c0 = float(np.median(y[below] * (phi_c - phi[below])))
        inverse = _fit_model("inverse", phi[below], y[below], dlog[below],
                             {"C": c0, "phi_c": phi_c}, {"phi_c": phi_c}, {}, {})
    else:
        reason = f"{int(below.sum())} plateau points below phi_c = {phi_c:g}; the fit needs 2"
    sel = rows[(rows["dim"] == dim) & (rows["S"] > 0)]
    beyond = int(((sel["phi"] >= phi_c) & (sel["phi"] < phi_j)).sum())
    return Fig2b(dim, phi_j, float(phi_c), source, pts, inverse, power,
                 int((~below).sum()), beyond, reason)


# --- local rate exponent -------------------------------------------------------------------------

@dataclass
class LocalRateExponents:
    """d ln Q / d ln gammadot between neighbouring rates of each phi (seeds averaged). table:
    columns n, phi, rate_lo, rate_hi, rate (their geometric mean), slope, err (from the two
    points' errors, taken as independent)."""

    quantity: str
    table: pd.DataFrame

    def pairs(self) -> list[tuple[float, float]]:
        """The (rate_lo, rate_hi) pairs of the table, slowest first."""
        p = self.table[["rate_lo", "rate_hi"]].drop_duplicates().sort_values("rate_lo")
        return [(float(a), float(b)) for a, b in p.itertuples(index=False)]

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"quantity": self.quantity,
                            "table": self.table.to_dict(orient="records")})


def local_rate_exponents(rows: pd.DataFrame, quantity: str = "S") -> LocalRateExponents:
    """The local exponent of ``quantity`` against the rate, per system size and phi, between
    each pair of neighbouring rates measured at that phi."""
    out = []
    for n, group in rows[rows[quantity] > 0].groupby("n"):
        data = _averaged(group, quantity)
        for phi, g in data.groupby("phi"):
            g = g.sort_values("rate")
            r = g["rate"].to_numpy(float)
            q, e = g[quantity].to_numpy(float), g[f"{quantity}_err"].to_numpy(float)
            for i in range(len(g) - 1):
                dln = math.log(r[i + 1] / r[i])
                out.append({"n": int(n), "phi": float(phi), "rate_lo": r[i], "rate_hi": r[i + 1],
                            "rate": math.sqrt(r[i] * r[i + 1]),
                            "slope": math.log(q[i + 1] / q[i]) / dln,
                            "err": math.hypot(e[i] / q[i], e[i + 1] / q[i + 1]) / dln})
    cols = ["n", "phi", "rate_lo", "rate_hi", "rate", "slope", "err"]
    return LocalRateExponents(quantity, pd.DataFrame(out, columns=cols))


# --- yield stress and S/P ------------------------------------------------------------------------

@dataclass
class YieldAndFriction:
    """S_Y and S/P against Phi = phi - phi_J at one phi_J and one system size.

    yield_points: per phi above phi_J the lowest rate's S (seeds averaged), with on_plateau
    where the next rate up agrees within three combined errors (``branches.fit_branch``'s
    rule); fit: the S_yield branch fitted on the plateau points (``branches.BranchFit``);
    theory: its exponent in the theory (y_Phi = Delta). friction: per (phi, rate) S/P with its
    error (S's and P's combined as independent: an upper bound, the two are correlated)."""

    n: int
    phi_j: float
    yield_points: pd.DataFrame
    fit: Any
    theory: float
    friction: pd.DataFrame

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"n": self.n, "phi_J": self.phi_j, "theory": self.theory,
                            "fit": self.fit.to_dict(),
                            "yield_points": self.yield_points.to_dict(orient="records"),
                            "friction": self.friction.to_dict(orient="records")})


def yield_and_friction(rows: pd.DataFrame, phi_j: float, theory: float) -> YieldAndFriction:
    """``rows``: one system size (the smallest is taken where there are several)."""
    n = int(rows["n"].min())
    rows = rows[rows["n"] == n]
    data = _averaged(rows[rows["S"] > 0], "S")
    pts = []
    for phi, g in data[data["phi"] - phi_j > AT_PHI_J].groupby("phi"):
        g = g.sort_values("rate")
        s, e = g["S"].to_numpy(float), g["S_err"].to_numpy(float)
        on = len(g) >= 2 and abs(math.log(s[0] / s[1])) <= 3 * math.hypot(e[0] / s[0],
                                                                           e[1] / s[1])
        pts.append({"phi": float(phi), "Phi": float(phi - phi_j), "S_Y": s[0], "err": e[0],
                    "rate": float(g["rate"].iloc[0]), "on_plateau": bool(on)})
    ypts = pd.DataFrame(pts, columns=["phi", "Phi", "S_Y", "err", "rate", "on_plateau"])
    fit = fit_branch(rows, "S_yield", phi_j, theory)
    s_avg = _averaged(rows[(rows["S"] > 0) & (rows["P"] > 0)], "S")
    p_avg = _averaged(rows[(rows["S"] > 0) & (rows["P"] > 0)], "P")
    fr = s_avg.merge(p_avg, on=["phi", "rate"])
    fr["Phi"] = fr["phi"] - phi_j
    fr["S_over_P"] = fr["S"] / fr["P"]
    fr["err"] = fr["S_over_P"] * np.hypot(fr["S_err"] / fr["S"], fr["P_err"] / fr["P"])
    friction = fr[["phi", "Phi", "rate", "S_over_P", "err"]].sort_values(["rate", "phi"])
    return YieldAndFriction(n, phi_j, ypts, fit, theory, friction.reset_index(drop=True))


# --- effective Bagnold exponent per size ---------------------------------------------------------

@dataclass
class BagnoldBetaBySize:
    """The effective Bagnold exponent between neighbouring plateau points, per system size
    and per phi_J. table: columns n, phi_J (the value used), phi_j_label, phi_lo, phi_hi (the
    pair, phi_lo < phi_hi), abs_phi_lo, abs_phi_hi, abs_phi (geometric mean), beta, err;
    plateaus: the plateau points per size (n, phi, value, err, rate)."""

    table: pd.DataFrame
    plateaus: pd.DataFrame
    phi_j: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"phi_J": self.phi_j, "table": self.table.to_dict(orient="records"),
                            "plateaus": self.plateaus.to_dict(orient="records")})


def bagnold_beta_by_size(rows: pd.DataFrame, dim: int, phi_j: Mapping[str, float],
                         select_at: float | None = None) -> BagnoldBetaBySize:
    """For each N of ``rows`` the plateau points of S/gammadot^2 (selected below
    ``select_at``, default the largest phi_J given, as ``fit_viscosity`` does with the
    paper's), and beta_eff between neighbours at each phi_J of ``phi_j`` (label -> value;
    only the points below that phi_J)."""
    top = float(select_at if select_at is not None else max(phi_j.values()))
    plateaus, table = [], []
    for n, group in rows.groupby("n"):
        pts = bagnold_points(group, dim, top)
        pts = pts[pts["on_plateau"].astype(bool)].sort_values("phi", ascending=False)
        for r in pts.itertuples():
            plateaus.append({"n": int(n), "phi": r.phi, "value": r.value, "err": r.err,
                             "rate": r.rate})
        for label, pj in phi_j.items():
            p = pts[pts["phi"] < pj]
            x = (pj - p["phi"]).to_numpy(float)
            y, e = p["value"].to_numpy(float), p["err"].to_numpy(float)
            ph = p["phi"].to_numpy(float)
            for i in range(len(p) - 1):
                dln = math.log(x[i + 1] / x[i])
                table.append({"n": int(n), "phi_J": float(pj), "phi_j_label": label,
                              "phi_lo": ph[i + 1], "phi_hi": ph[i], "abs_phi_lo": x[i],
                              "abs_phi_hi": x[i + 1], "abs_phi": math.sqrt(x[i] * x[i + 1]),
                              "beta": -math.log(y[i + 1] / y[i]) / dln,
                              "err": math.hypot(e[i] / y[i], e[i + 1] / y[i + 1]) / dln})
    cols = ["n", "phi_J", "phi_j_label", "phi_lo", "phi_hi", "abs_phi_lo", "abs_phi_hi",
            "abs_phi", "beta", "err"]
    return BagnoldBetaBySize(pd.DataFrame(table, columns=cols),
                             pd.DataFrame(plateaus, columns=["n", "phi", "value", "err",
                                                             "rate"]),
                             {k: float(v) for k, v in phi_j.items()})
