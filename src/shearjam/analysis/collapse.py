"""Fits of phi_J and the critical exponents from a summary table, with uncertainties.

* ``fit_collapse``: data collapse of T, S or omega (or several jointly) for one dimension. The
  collapse is done in log space, Y = log Q - a log|Phi| against X = log rate - alpha log|Phi|;
  amplitudes only shift the curves and do not enter. Its quality is the Houdayer-Hartmann
  measure (J. Houdayer & A. K. Hartmann, PRB 70, 014418 (2004)): every point is compared with a
  weighted straight line through the bracketing points of all other curves of its branch, and
  chi^2 terms (Y - Ybar)^2 / (dY^2 + dYbar^2) are summed over both branches. Errors come from a
  parametric bootstrap (log Q + N(0, dlog Q), refitted).
* ``fit_viscosity``: the Bagnold coefficient S/rate^2 below phi_J against B |phi_J - phi|^-beta
  (free beta, and beta fixed at the theory's 4) and the alternative C / (phi_c - phi), Fig. 2.
* ``fit_omega_envelope``: omega ~ A (phi - phi_J)^z_phi in the jammed phase as rate -> 0, Fig. 3.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
from numba import njit
from scipy.optimize import least_squares
from scipy.stats import chi2 as chi2_dist

from shearjam._numba_cache import lock_cache_files
from shearjam.analysis.theory import (
    PHI_J,
    QUANTITIES,
    THEORY_CLASS,
    derived_exponents,
    exponents,
    table_delta,
    table_dynamics,
    table_exponents,
)
from shearjam.errors import ConfigError
from shearjam.jsonable import to_jsonable

lock_cache_files()  # before the kernels below are compiled or loaded from the cache

#: Name of the |Phi| exponent of each quantity, and of its rate exponent.
PHI_EXPONENT = {q: spec[0] for q, spec in QUANTITIES.items()}
RATE_EXPONENT = {q: spec[1] for q, spec in QUANTITIES.items()}
#: Names of the optional correction to scaling (``fit_collapse(correction=True)``): an
#: amplitude per quantity and one exponent, log Q -> log Q - corr_Q |Phi|^omega_corr
CORRECTION = {q: f"corr_{q}" for q in QUANTITIES}
CORRECTION_EXPONENT = "omega_corr"


class InsufficientDataError(ConfigError):
    """The table holds too little data for the requested fit."""


def _check_int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ConfigError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
            or not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a real number > 0, got {value!r}")
    return float(value)


def _select(df: pd.DataFrame, dim: int, columns: Iterable[str]) -> pd.DataFrame:
    """Rows of dimension dim with finite phi, rate > 0 and the given columns present."""
    need = {"dim", "phi", "rate", *columns}
    missing = sorted(need - set(df.columns))
    if missing:
        raise ConfigError(f"the table lacks column(s) {', '.join(missing)}")
    dims = sorted(int(d) for d in pd.unique(df["dim"]))
    if dim not in dims:
        raise InsufficientDataError(f"dim = {dim} is not in the table (dims: {dims})")
    sub = df[(df["dim"] == dim) & np.isfinite(df["phi"]) & (df["rate"] > 0)]
    return sub


def _log_errors(values: np.ndarray, errors: np.ndarray, floor: float) -> np.ndarray:
    """Relative errors (= errors of the natural log), missing ones set to floor, at least floor."""
    rel = np.where(np.isfinite(errors) & (errors > 0), errors / values, floor)
    return np.maximum(rel, floor)


def _theory(dim: int, data: pd.DataFrame) -> dict[str, float]:
    """Theory values of every fitted or derived collapse/viscosity/omega parameter, for the
    Delta and the dynamics of ``data`` (one dimension's rows). For overdamped or drag data
    the theory leaves beta free: it is fitted from the data (``theory.table_exponents``), or,
    where that fails, the exponents are NaN."""
    dynamics = table_dynamics(data)
    if THEORY_CLASS[dynamics] == "inertial":
        e = exponents(table_delta(data))
        beta = -derived_exponents(e)["bagnold_viscosity"]
    else:
        try:
            e = table_exponents(data, dim=dim)
        except ConfigError:
            nan = math.nan
            e = exponents(table_delta(data), dynamics, 1.0)
            e = type(e)(nan, nan, e.y_phi, nan, 0.0, 0.0)
        beta = -derived_exponents(e, dynamics)["newtonian_viscosity"]
    out: dict[str, float] = {**e.as_dict(), "beta": beta}
    if dim in PHI_J:
        out["phi_J"] = PHI_J[dim]
    return out




# --- the Houdayer-Hartmann collapse quality ----------------------------------------------------

@njit(cache=True, error_model="numpy")
def _hh_kernel(X: np.ndarray, Y: np.ndarray, dY: np.ndarray, start: np.ndarray,
               length: np.ndarray, branch: np.ndarray, curve: np.ndarray) -> tuple[float, int]:
    """Houdayer-Hartmann chi^2 sum and number of overlapping points.

    X, Y, dY: (P,) scaled points, sorted by X within each curve; curve m holds points
    start[m] .. start[m] + length[m] - 1 and lies on branch[m] (+1, -1; 0: left out).
    """
    chi2 = 0.0
    n = 0
    for p in range(X.shape[0]):
        b = branch[curve[p]]
        if b == 0:
            continue
        x = X[p]
        s0 = s1 = s2 = sy = sxy = 0.0
        for m in range(start.shape[0]):
            a, size = start[m], length[m]
            if m == curve[p] or branch[m] != b or size < 2 or x < X[a] or x > X[a + size - 1]:
                continue
            lo, hi = 0, size - 1  # bracket: X[a + lo] <= x <= X[a + lo + 1]
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if X[a + mid] <= x:
                    lo = mid
                else:
                    hi = mid
            for j in range(a + lo, a + lo + 2):
                w = 1.0 / dY[j] ** 2
                dx = X[j] - x
                s0 += w
                s1 += w * dx
                s2 += w * dx * dx
                sy += w * Y[j]
                sxy += w * dx * Y[j]
        if s0 == 0.0:
            continue
        det = s0 * s2 - s1 * s1
        if det > 1e-10 * s0 * s2:
            y_bar, var = (s2 * sy - s1 * sxy) / det, s2 / det
        else:  # all neighbours at one X: their weighted mean
            y_bar, var = sy / s0, 1.0 / s0
        chi2 += (Y[p] - y_bar) ** 2 / (dY[p] ** 2 + var)
        n += 1
    return chi2, n


@njit(cache=True, error_model="numpy")
def _scaled_chi2(curve_phi: np.ndarray, curve: np.ndarray, start: np.ndarray,
                 length: np.ndarray, log_rate: np.ndarray, log_y: np.ndarray,
                 dlog_y: np.ndarray, phi_j: float, a: float, alpha: float, corr: float,
                 omega_corr: float) -> tuple[float, int]:
    """``_hh_kernel`` of the points scaled with (phi_J, a, alpha): X = log rate - alpha
    log|Phi|, Y = log y - a log|Phi| - corr |Phi|^omega_corr (the leading correction to
    scaling, Q = |Phi|^a F(x) exp(corr |Phi|^omega_corr); corr = 0: none); a curve at Phi = 0
    cannot be scaled and is left out. (One compiled call per evaluation: the fits evaluate it
    about a million times.)"""
    m = curve_phi.shape[0]
    log_phi = np.empty(m)
    branch = np.empty(m, dtype=np.int64)
    for c in range(m):
        Phi = curve_phi[c] - phi_j
        log_phi[c] = np.log(abs(Phi)) if Phi != 0.0 else 0.0
        branch[c] = 1 if Phi > 0.0 else (-1 if Phi < 0.0 else 0)
    p = log_rate.shape[0]
    X = np.empty(p)
    Y = np.empty(p)
    for k in range(p):
        lp = log_phi[curve[k]]
        X[k] = log_rate[k] - alpha * lp
        Y[k] = log_y[k] - a * lp
        if corr != 0.0:
            Y[k] -= corr * np.exp(omega_corr * lp)
    return _hh_kernel(X, Y, dlog_y, start, length, branch, curve)


@dataclass(frozen=True)
class _Curves:
    """One quantity's data of one dimension in log space; points sorted by curve (phi), rate.

    Shapes: M curves, P points.
    """

    curve_phi: np.ndarray   # (M,) phi of each curve
    curve: np.ndarray       # (P,) curve index of each point
    start: np.ndarray       # (M,) first point of each curve
    length: np.ndarray      # (M,) points per curve
    log_rate: np.ndarray    # (P,)
    log_y: np.ndarray       # (P,)
    dlog_y: np.ndarray      # (P,) error of log_y

    @classmethod
    def from_table(cls, df: pd.DataFrame, quantity: str, dim: int,
                   rel_err_floor: float) -> _Curves:
        sub = _select(df, dim, [quantity])
        y = sub[quantity].to_numpy(float)
        err = sub[f"{quantity}_err"].to_numpy(float) if f"{quantity}_err" in sub else \
            np.full(len(sub), np.nan)
        keep = np.isfinite(y) & (y > 0)
        sub, y, err = sub[keep], y[keep], err[keep]
        if len(sub) == 0:
            raise InsufficientDataError(f"no usable (finite, > 0) {quantity} for dim = {dim}")
        order = np.lexsort((sub["rate"].to_numpy(float), sub["phi"].to_numpy(float)))
        curve_phi, curve = np.unique(sub["phi"].to_numpy(float)[order], return_inverse=True)
        length = np.bincount(curve, minlength=len(curve_phi))
        start = np.concatenate([[0], np.cumsum(length)[:-1]])
        return cls(curve_phi, curve.astype(np.int64), start.astype(np.int64),
                   length.astype(np.int64), np.log(sub["rate"].to_numpy(float)[order]),
                   np.log(y[order]), _log_errors(y[order], err[order], rel_err_floor))

    @property
    def n_points(self) -> int:
        return len(self.curve)

    def with_noise(self, rng: np.random.Generator) -> _Curves:
        """A parametric bootstrap replica: log y + N(0, dlog y)."""
        noise = self.dlog_y * rng.standard_normal(self.n_points)
        return replace(self, log_y=self.log_y + noise)

    def resampled(self, rng: np.random.Generator) -> _Curves:
        """A case-resampling replica: each curve's points drawn again with replacement (as
        many as it has, kept in rate order), so that the spread of the replicas is that of
        the data about the collapse, whatever their stated errors."""
        pick = np.concatenate([np.sort(a + rng.integers(0, n, n))
                               for a, n in zip(self.start, self.length, strict=True)])
        return replace(self, log_rate=self.log_rate[pick], log_y=self.log_y[pick],
                       dlog_y=self.dlog_y[pick])

    def chi2(self, phi_j: float, a: float, alpha: float, corr: float = 0.0,
             omega_corr: float = 0.0) -> tuple[float, int]:
        """(sum of HH chi^2 terms, number of points that overlap another curve of their branch)
        for the collapse log y - a log|Phi| - corr |Phi|^omega_corr against log rate - alpha
        log|Phi|."""
        return _scaled_chi2(self.curve_phi, self.curve, self.start, self.length,
                            self.log_rate, self.log_y, self.dlog_y, float(phi_j), float(a),
                            float(alpha), float(corr), float(omega_corr))


def not_determined(reason: str) -> str:
    """How every printer renders a number the data do not determine."""
    return f"not determined ({reason})"


@dataclass(frozen=True)
class CollapseQuality:
    """Houdayer-Hartmann chi^2 of a collapse, its number of overlapping points and chi2/n."""

    chi2: float
    n_overlap: int
    n_points: int

    @property
    def per_point(self) -> float:
        """chi2 / n_overlap (HH's S: about 1 for a collapse within the errors); NaN when no
        point overlaps."""
        return self.chi2 / self.n_overlap if self.n_overlap else math.nan

    @property
    def undetermined(self) -> str:
        """Why this collapse has no quality ('' when it has one): fewer points overlap another
        curve of their branch than a fitted collapse needs (``required_overlap``), so the
        chi^2 compares almost nothing (and at zero overlap, nothing)."""
        need = required_overlap(self.n_points)
        if self.n_overlap == 0:
            return f"none of the {self.n_points} points overlaps another curve of its branch"
        if self.n_overlap < need:
            return (f"only {self.n_overlap} of {self.n_points} points overlap another curve of "
                    f"their branch; a collapse needs {need}")
        return ""

    @property
    def quality(self) -> float:
        """``per_point`` where the collapse has a quality, else NaN (``undetermined`` says why)."""
        return math.nan if self.undetermined else self.per_point

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({**asdict(self), "quality": self.quality,
                            "undetermined": self.undetermined})


def _as_quantities(quantity: str | Sequence[str]) -> tuple[str, ...]:
    qs = (quantity,) if isinstance(quantity, str) else tuple(quantity)
    bad = [q for q in qs if q not in QUANTITIES]
    if not qs or bad or len(set(qs)) != len(qs):
        raise ConfigError(
            f"quantity must be one or several distinct of {', '.join(QUANTITIES)}; got {quantity!r}"
        )
    return qs


def _joint_chi2(curves: Sequence[tuple[str, _Curves]], params: Mapping[str, float]
                ) -> CollapseQuality:
    chi2, n = 0.0, 0
    for q, c in curves:
        c2, k = c.chi2(params["phi_J"], params[PHI_EXPONENT[q]], params["alpha"],
                       params.get(CORRECTION[q], 0.0), params.get(CORRECTION_EXPONENT, 0.0))
        chi2, n = chi2 + c2, n + k
    return CollapseQuality(chi2, n, sum(c.n_points for _, c in curves))


def _load_curves(df: pd.DataFrame, quantities: Sequence[str], dim: int,
                 rel_err_floor: float) -> list[tuple[str, _Curves]]:
    return [(q, _Curves.from_table(df, q, dim, rel_err_floor)) for q in quantities]


def collapse_quality(df: pd.DataFrame, quantity: str | Sequence[str] = "S", dim: int = 2,
                     params: Mapping[str, float] | None = None,
                     rel_err_floor: float = 1e-3) -> CollapseQuality:
    """Collapse quality of one dimension's data at given parameters (default: the theory's).

    params: any of phi_J, alpha and the |Phi| exponents x_phi (T), y_phi (S), z_phi (omega).
    """
    quantities = _as_quantities(quantity)
    theory = _theory(dim, _select(df, dim, []))
    full = {**theory, **(params or {})}
    if "phi_J" not in full:
        raise ConfigError(f"no phi_J known for dim = {dim}; pass params={{'phi_J': ...}}")
    return _joint_chi2(_load_curves(df, quantities, dim, rel_err_floor), full)


# --- fitting the collapse ----------------------------------------------------------------------

@dataclass
class CollapseFit:
    """Result of ``fit_collapse``.

    params/errors: fitted values and bootstrap standard deviations of phi_J, alpha, the |Phi|
    exponent(s) and the derived rate exponent(s) (e.g. y_gamma = y_phi / alpha); fixed: the
    parameters held fixed; theory: the paper's values; quality: chi2/dof of the HH measure
    (dof = overlapping points - free parameters); quality_theory: the same at the theory's
    parameters (paper phi_J and exponents), on its n_overlap_theory overlapping points, NaN
    where those are fewer than a collapse needs (quality_theory_undetermined says why).
    at_overlap_limit: the overlap limit is active: the fit overlaps no more points than a
    collapse needs (``required_overlap``), and with fewer required it moves to fewer
    overlapping points and a better HH quality per point, so the limit, not the data, sets
    the parameters.
    undetermined: the parameters the data do not determine, each with the reason
    (``_collapse_verdict``); their params and errors are NaN, and ``optimum`` keeps where the
    search stopped (to draw the scaled data with, not a measurement).
    """

    dim: int
    quantities: tuple[str, ...]
    params: dict[str, float]
    errors: dict[str, float]
    fixed: dict[str, float]
    theory: dict[str, float]
    quality: float
    chi2: float
    dof: int
    n_points: int
    n_overlap: int
    quality_theory: float
    n_overlap_theory: int
    at_overlap_limit: bool
    n_bootstrap: int
    phi_j_interval: tuple[float, float]
    undetermined: dict[str, str] = field(default_factory=dict)
    quality_theory_undetermined: str = ""
    optimum: dict[str, float] = field(default_factory=dict, repr=False)
    bootstrap: dict[str, list[float]] = field(default_factory=dict, repr=False)

    @property
    def determined(self) -> bool:
        """Whether the data determine every fitted parameter."""
        return not self.undetermined

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (bootstrap samples and the search's optimum left out: an
        undetermined parameter is null, with its reason in 'undetermined')."""
        d = asdict(self)
        d.pop("bootstrap")
        d.pop("optimum")
        return to_jsonable(d)


def _phi_j_intervals(curve_phis: np.ndarray, phi_j0: float, scan: int) -> list[tuple[float, float]]:
    """Gaps between neighbouring curve phis (plus one outer gap on each side), the one holding
    phi_j0 and up to ``scan`` on either side of it."""
    phis = np.unique(curve_phis)
    width = max(float(np.ptp(phis)), 1e-3) / 2
    edges = np.concatenate([[phis[0] - width], phis, [phis[-1] + width]])
    k = int(np.clip(np.searchsorted(edges, phi_j0) - 1, 0, len(edges) - 2))
    lo, hi = max(0, k - scan), min(len(edges) - 2, k + scan)
    return [(float(edges[i]), float(edges[i + 1])) for i in range(lo, hi + 1)]


_STEP = {"phi_J": 0.15, "alpha": 0.25}  # initial simplex steps (phi_J: fraction of its interval)
_BOUNDS = {"alpha": (0.05, 20.0), "omega_corr": (0.25, 3.0)}
_EXPONENT_BOUNDS = (-20.0, 20.0)
_PHI_MARGIN = 0.01  # phi_J stays this fraction of its interval away from the data phis
_PENALTY = 1e6  # objective of a collapse with too little overlap (plus 1e6 per missing point)
_XATOL, _FATOL, _MAXITER = 1e-4, 1e-6, 4000  # Nelder-Mead stop: parameters, objective, steps


#: what to tell a reader of a fit with ``CollapseFit.at_overlap_limit`` set
OVERLAP_LIMIT_NOTE = ("At the overlap limit (a third of the points must overlap): the limit, "
                      "not the data, sets the parameters; more rates per phi would free them")


def required_overlap(n_points: int) -> int:
    """Overlapping points a fitted collapse needs: a third of the points, at least 3."""
    return max(3, n_points // 3)


@njit(cache=True, error_model="numpy")
def _packed_objective(v: np.ndarray, free: np.ndarray, base: np.ndarray, lo: float, hi: float,
                      curve_offset: np.ndarray, point_offset: np.ndarray,
                      curve_phi: np.ndarray, curve: np.ndarray, start: np.ndarray,
                      length: np.ndarray, log_rate: np.ndarray, log_y: np.ndarray,
                      dlog_y: np.ndarray, n_required: int, n_total: int) -> float:
    """HH chi^2 per overlapping point of G quantities' curves, packed one after the other
    (quantity g: curves curve_offset[g] .. curve_offset[g + 1] - 1, points point_offset[g] ..,
    with its own curve indices and starts), at the parameters base (2 G + 3,) = (phi_J, alpha,
    |Phi| exponent of each quantity, correction amplitude of each, correction exponent) with
    base[free[i]] = v[i]. A free phi_J is v's fraction u
    of the interval [lo, hi]. A collapse overlapping fewer than n_required points scores the
    penalty ``_PENALTY`` (1 + n_total - overlap)."""
    p = base.copy()
    phi_j = p[0]
    for i in range(free.shape[0]):
        p[free[i]] = v[i]
        if free[i] == 0:  # a free phi_J is searched as its place in the interval
            phi_j = lo + (hi - lo) * v[i]
    chi2, n = 0.0, 0
    groups = curve_offset.shape[0] - 1
    for g in range(groups):
        c0, c1 = curve_offset[g], curve_offset[g + 1]
        q0, q1 = point_offset[g], point_offset[g + 1]
        c2, k = _scaled_chi2(curve_phi[c0:c1], curve[q0:q1], start[c0:c1], length[c0:c1],
                             log_rate[q0:q1], log_y[q0:q1], dlog_y[q0:q1], phi_j, p[2 + g],
                             p[1], p[2 + groups + g], p[2 + 2 * groups])
        chi2, n = chi2 + c2, n + k
    # Too little overlap means the curves were pushed apart, not collapsed.
    if n < n_required:
        return _PENALTY * (1 + n_total - n)
    return chi2 / n


@njit(cache=True, error_model="numpy")
def _trial_value(factor: float, xbar: np.ndarray, worst: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, trial: np.ndarray, objective_args: tuple) -> float:
    """The Nelder-Mead trial point (1 + factor) xbar - factor worst, clipped to [lower, upper],
    into ``trial``, and its ``_packed_objective``."""
    for i in range(xbar.shape[0]):
        x = (1.0 + factor) * xbar[i] - factor * worst[i]
        trial[i] = min(max(x, lower[i]), upper[i])
    return _packed_objective(trial, *objective_args)


@njit(cache=True, error_model="numpy")
def _sort_simplex(sim: np.ndarray, fsim: np.ndarray) -> None:
    """Vertices (n + 1, n) and their values (n + 1,) ordered by value, in place; stable (ties
    keep their order, as numpy's sort of so few values does)."""
    for j in range(1, fsim.shape[0]):
        k = j
        while k > 0 and fsim[k] < fsim[k - 1]:
            fsim[k], fsim[k - 1] = fsim[k - 1], fsim[k]
            for i in range(sim.shape[1]):
                sim[k, i], sim[k - 1, i] = sim[k - 1, i], sim[k, i]
            k -= 1


@njit(cache=True, error_model="numpy")
def _converged(sim: np.ndarray, fsim: np.ndarray, xatol: float, fatol: float) -> bool:
    """Every vertex within xatol of the best (sim[0]) in each parameter, and within fatol of
    its value."""
    for j in range(1, fsim.shape[0]):
        if abs(fsim[j] - fsim[0]) > fatol:
            return False
        for i in range(sim.shape[1]):
            if abs(sim[j, i] - sim[0, i]) > xatol:
                return False
    return True


@njit(cache=True, error_model="numpy")
def _nelder_mead(simplex: np.ndarray, lower: np.ndarray, upper: np.ndarray, xatol: float,
                 fatol: float, maxiter: int, objective_args: tuple) -> tuple[np.ndarray, float]:
    """Nelder-Mead minimum (x, value) of ``_packed_objective(x, *objective_args)`` from an
    initial simplex (n + 1, n), every trial point clipped to [lower, upper].

    The rules are scipy's ``minimize(method="Nelder-Mead", bounds=...)`` with its standard
    coefficients (reflection 1, expansion 2, contraction 1/2, shrink 1/2): the same simplex
    reflected into the bounds at the start, the same trial points, a stable sort of the
    vertices, and the stop when every vertex lies within xatol of the best one and within
    fatol of its value, or after maxiter - 1 iterations; on the same objective it takes the
    same steps (``test_compiled_nelder_mead_takes_scipys_steps``). Compiled, because a report
    runs about 46 000 minimisations, and scipy's loop costs several times the objective per
    step.
    """
    n = simplex.shape[1]
    sim = np.empty_like(simplex)
    fsim = np.empty(n + 1)
    for j in range(n + 1):
        for i in range(n):
            x = simplex[j, i]
            x = 2.0 * upper[i] - x if x > upper[i] else x
            sim[j, i] = min(max(x, lower[i]), upper[i])
        fsim[j] = _packed_objective(sim[j], *objective_args)
    _sort_simplex(sim, fsim)
    xbar = np.empty(n)
    trial = np.empty(n)
    reflected = np.empty(n)
    iterations = 1
    while iterations < maxiter and not _converged(sim, fsim, xatol, fatol):
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += sim[j, i]
            xbar[i] = total / n
        worst = sim[n]
        f_reflected = _trial_value(1.0, xbar, worst, lower, upper, reflected, objective_args)
        f_new, new, shrink = f_reflected, reflected, False
        if f_reflected < fsim[0]:
            f_expanded = _trial_value(2.0, xbar, worst, lower, upper, trial, objective_args)
            if f_expanded < f_reflected:
                f_new, new = f_expanded, trial
        elif f_reflected >= fsim[n - 1]:
            inside = f_reflected >= fsim[n]
            f_contracted = _trial_value(-0.5 if inside else 0.5, xbar, worst, lower, upper,
                                        trial, objective_args)
            f_new, new = f_contracted, trial
            shrink = f_contracted >= fsim[n] if inside else f_contracted > f_reflected
        if shrink:
            for j in range(1, n + 1):
                for i in range(n):
                    x = sim[0, i] + 0.5 * (sim[j, i] - sim[0, i])
                    sim[j, i] = min(max(x, lower[i]), upper[i])
                fsim[j] = _packed_objective(sim[j], *objective_args)
        else:
            sim[n] = new
            fsim[n] = f_new
        iterations += 1
        _sort_simplex(sim, fsim)
    return sim[0].copy(), fsim[0]


class _Objective:
    """HH chi^2 per overlapping point as a function of the free parameters, in a phi_J interval.

    phi_J is mapped to u in [margin, 1 - margin] of the interval; other parameters as they are.
    The curves of all quantities are packed into one set of arrays for the compiled
    ``_packed_objective`` and ``_nelder_mead``.
    """

    def __init__(self, curves: Sequence[tuple[str, _Curves]], free: Sequence[str],
                 fixed: Mapping[str, float], interval: tuple[float, float],
                 n_required: int | None = None):
        self.curves, self.free, self.fixed = curves, list(free), dict(fixed)
        self.interval = interval
        self.n_total = sum(c.n_points for _, c in curves)
        self.n_required = required_overlap(self.n_total) if n_required is None else n_required
        self.names = ["phi_J", "alpha", *(PHI_EXPONENT[q] for q, _ in curves),
                      *(CORRECTION[q] for q, _ in curves), CORRECTION_EXPONENT]
        base = np.array([float(self.fixed.get(n, 0.0)) for n in self.names])
        free_index = np.array([self.names.index(n) for n in self.free], dtype=np.int64)
        parts = [c for _, c in curves]
        cat = np.concatenate
        self._args = (
            free_index, base, float(interval[0]), float(interval[1]),
            cat([[0], np.cumsum([len(c.curve_phi) for c in parts])]).astype(np.int64),
            cat([[0], np.cumsum([c.n_points for c in parts])]).astype(np.int64),
            cat([c.curve_phi for c in parts]), cat([c.curve for c in parts]),
            cat([c.start for c in parts]), cat([c.length for c in parts]),
            cat([c.log_rate for c in parts]), cat([c.log_y for c in parts]),
            cat([c.dlog_y for c in parts]), int(self.n_required), int(self.n_total))

    def to_params(self, v: np.ndarray) -> dict[str, float]:
        p = dict(self.fixed)
        for name, value in zip(self.free, v, strict=True):
            p[name] = float(value)
        if "phi_J" in self.free:
            lo, hi = self.interval
            p["phi_J"] = lo + (hi - lo) * p["phi_J"]
        return p

    def to_vector(self, params: Mapping[str, float]) -> np.ndarray:
        lo, hi = self.interval
        v = [params[n] if n != "phi_J" else (params[n] - lo) / (hi - lo) for n in self.free]
        return np.clip(np.array(v, dtype=float), *np.array(self.bounds()).T)

    def bounds(self) -> list[tuple[float, float]]:
        out = []
        for n in self.free:
            if n == "phi_J":
                out.append((_PHI_MARGIN, 1 - _PHI_MARGIN))
            else:
                out.append(_BOUNDS.get(n, _EXPONENT_BOUNDS))
        return out

    def __call__(self, v: np.ndarray) -> float:
        return _packed_objective(np.asarray(v, dtype=float), *self._args)

    def minimize(self, starts: Iterable[Mapping[str, float]]) -> tuple[dict[str, float], float]:
        """Nelder-Mead from each start; the best (params, objective)."""
        best: tuple[dict[str, float], float] = ({}, math.inf)
        if not self.free:
            return dict(self.fixed), self(np.array([]))
        lower, upper = (np.array(b, dtype=float) for b in zip(*self.bounds(), strict=True))
        for start in starts:
            v0 = self.to_vector(start)
            simplex = [v0]
            for i, n in enumerate(self.free):
                step = np.zeros_like(v0)
                step[i] = _STEP.get(n, 0.25) * (1 if v0[i] < 0.5 or n != "phi_J" else -1)
                simplex.append(v0 + step)
            x, value = _nelder_mead(np.array(simplex), lower, upper, _XATOL, _FATOL, _MAXITER,
                                    self._args)
            if value < best[1]:
                best = (self.to_params(x), float(value))
        return best


def _interval_starts(start: Mapping[str, float], interval: tuple[float, float]
                     ) -> list[dict[str, float]]:
    """Starts inside a phi_J interval: the given one if it lies there, and two more."""
    lo, hi = interval
    inside = lo < start["phi_J"] < hi
    us = (0.2, 0.8) if inside else (0.5, 0.2, 0.8)
    return ([dict(start)] if inside else []) + [{**start, "phi_J": lo + u * (hi - lo)} for u in us]


def _parse_fix(fix: Mapping[str, float] | Iterable[str] | None, start: Mapping[str, float],
               names: Sequence[str]) -> dict[str, float]:
    if fix is None:
        return {}
    fixed = dict(fix) if isinstance(fix, Mapping) else {n: start[n] for n in fix}
    unknown = sorted(set(fixed) - set(names))
    if unknown:
        raise ConfigError(f"fix names unknown parameter(s) {unknown}; allowed: {list(names)}")
    return {k: float(v) for k, v in fixed.items()}


def _add_derived(params: dict[str, float], quantities: Sequence[str]) -> dict[str, float]:
    out = dict(params)
    for q in quantities:
        out[RATE_EXPONENT[q]] = params[PHI_EXPONENT[q]] / params["alpha"]
    return out


def fit_collapse(df: pd.DataFrame, quantity: str | Sequence[str] = "S", dim: int = 2,
                 initial: Mapping[str, float] | None = None,
                 fix: Mapping[str, float] | Iterable[str] | None = None,
                 n_bootstrap: int = 100, seed: int = 0, scan: int = 2,
                 rel_err_floor: float = 1e-3, correction: bool = False,
                 bootstrap: str = "parametric") -> CollapseFit:
    """Fit phi_J, alpha and the |Phi| exponent(s) by collapsing one dimension's curves.

    quantity: 'T', 'S', 'omega', or a sequence of them for a joint fit sharing phi_J and alpha
    (each keeps its own |Phi| exponent). initial: start values (default: the theory's and the
    paper's phi_J; data midpoint if the dimension has none). fix: parameters held fixed, a
    dict of values or names (fixed at their initial values). scan: phi_J is searched in the
    gap between data phis holding its start value and ``scan`` gaps on either side (it cannot
    sit on a data phi). n_bootstrap: parametric bootstrap replicas for the errors (0: none).
    rel_err_floor: smallest relative error of a point (also used where errors are missing).
    correction: also fit a leading correction to scaling, log Q - corr_Q |Phi|^omega_corr
    (an amplitude ``corr_<Q>`` per quantity and one exponent ``omega_corr``, started at 0 and
    1), in the manner of the corrections of Vagberg, Olsson & Teitel: it vanishes at phi_J,
    and takes up the drift of the curves far from it that would otherwise bend the exponents.
    bootstrap: "parametric" (each point's log y + N(0, its error)) or "points" (each curve's
    points resampled with replacement: the data's own scatter about the collapse).
    """
    quantities = _as_quantities(quantity)
    n_bootstrap = _check_int("n_bootstrap", n_bootstrap, 0)
    if bootstrap not in ("parametric", "points"):
        raise ConfigError(f"bootstrap must be 'parametric' or 'points', got {bootstrap!r}")
    scan = _check_int("scan", scan, 0)
    rel_err_floor = _check_positive("rel_err_floor", rel_err_floor)
    curves = _load_curves(df, quantities, dim, rel_err_floor)
    theory = _theory(dim, _select(df, dim, []))
    names = ["phi_J", "alpha", *(PHI_EXPONENT[q] for q in quantities)]
    if correction:
        names += [*(CORRECTION[q] for q in quantities), CORRECTION_EXPONENT]
    all_phi = np.concatenate([c.curve_phi for _, c in curves])
    start = {n: theory[n] for n in names if n in theory}
    if correction:
        start.update({CORRECTION[q]: 0.0 for q in quantities}, **{CORRECTION_EXPONENT: 1.0})
    start.setdefault("phi_J", float(np.median(all_phi)))
    if initial:
        unknown = sorted(set(initial) - set(names))
        if unknown:
            raise ConfigError(f"initial names unknown parameter(s) {unknown}; allowed: {names}")
        start.update({k: float(v) for k, v in initial.items()})
    fixed = _parse_fix(fix, start, names)
    free = [n for n in names if n not in fixed]
    _check_enough(curves, len(free))

    intervals = ([(fixed["phi_J"], fixed["phi_J"])] if "phi_J" in fixed
                 else _phi_j_intervals(all_phi, start["phi_J"], scan))
    params, value, interval = _search(curves, free, fixed, intervals, [start])
    if value >= _PENALTY:
        # every start stayed where the curves do not overlap enough: the objective is flat
        # there, so the 'optimum' would be the start values themselves
        overlap = _joint_chi2(curves, params).n_overlap if params else 0
        n_points = sum(c.n_points for _, c in curves)
        raise InsufficientDataError(
            f"{'+'.join(quantities)}: no start of the collapse fit reaches the overlap it "
            f"needs ({required_overlap(n_points)} of {n_points} points on another curve of "
            f"their branch; the best start has {overlap}); the curves need more rates each, "
            "or volume fractions closer together")
    params, interval, limited = _check_limit(curves, free, fixed, intervals, start,
                                             (params, value, interval))
    quality = _joint_chi2(curves, params)
    dof = max(quality.n_overlap - len(free), 1)

    rng = np.random.default_rng(seed)
    samples: dict[str, list[float]] = {n: [] for n in _add_derived(params, quantities)}
    for _ in range(n_bootstrap):
        # every replica searches all phi_J gaps again: the best gap itself can change, and an
        # error confined to one gap would understate the uncertainty of phi_J
        replica = [(q, c.with_noise(rng) if bootstrap == "parametric" else c.resampled(rng))
                   for q, c in curves]
        p, value = {}, math.inf
        for iv in intervals:
            inside = "phi_J" in fixed or iv[0] < params["phi_J"] < iv[1]
            start_iv = params if inside else {**params, "phi_J": 0.5 * (iv[0] + iv[1])}
            p_iv, v_iv = _Objective(replica, free, fixed, iv).minimize([start_iv])
            if v_iv < value:
                p, value = p_iv, v_iv
        if value < _PENALTY:
            for k, v in _add_derived(p, quantities).items():
                samples[k].append(v)
    derived = _add_derived(params, quantities)
    errors = {k: (float(np.std(v, ddof=1)) if len(v) > 1 and k not in fixed else math.nan)
              for k, v in samples.items()}
    n_replicas = len(next(iter(samples.values())))
    undetermined = _collapse_verdict(curves, quantities, derived, errors, free, interval,
                                     limited, quality.n_overlap, n_bootstrap,
                                     n_replicas)
    theory_q = _joint_chi2(curves, theory) if "phi_J" in theory else None
    theory_why = theory_q.undetermined if theory_q else f"no paper phi_J for dim = {dim}"
    return CollapseFit(
        dim=dim, quantities=quantities,
        params={k: math.nan if k in undetermined else v for k, v in derived.items()},
        errors={k: math.nan if k in undetermined else v for k, v in errors.items()},
        fixed=fixed, theory={k: theory[k] for k in derived if k in theory},
        quality=quality.chi2 / dof, chi2=quality.chi2, dof=dof, n_points=quality.n_points,
        n_overlap=quality.n_overlap,
        quality_theory=theory_q.quality if theory_q else math.nan,
        n_overlap_theory=theory_q.n_overlap if theory_q else 0,
        at_overlap_limit=limited, n_bootstrap=n_replicas, phi_j_interval=interval,
        undetermined=undetermined, quality_theory_undetermined=theory_why, optimum=derived,
        bootstrap=samples,
    )


#: how close (as a fraction of its gap) to the end of its allowed range a free phi_J counts as
#: pressed against it
_AT_EDGE = 1e-3


def _spans_range(err: float, lo: float, hi: float) -> bool:
    """Whether an error is at least that of a value spread evenly over [lo, hi],
    (hi - lo) / sqrt(12): the data then say no more than that the value lies in the range."""
    return math.isfinite(err) and math.isfinite(hi - lo) and err >= (hi - lo) / math.sqrt(12)


def _spread_text(err: float, lo: float, hi: float) -> str:
    return (f"{err:.2g} is that of a value spread evenly over its whole range "
            f"{lo:.5g} .. {hi:.5g}")


def _collapse_verdict(curves: Sequence[tuple[str, _Curves]], quantities: Sequence[str],
                      params: Mapping[str, float], errors: Mapping[str, float],
                      free: Sequence[str], interval: tuple[float, float], limited: bool,
                      n_overlap: int, n_requested: int, n_replicas: int) -> dict[str, str]:
    """The free parameters (and rate exponents) of a collapse fit that the data do not
    determine, each with the reason.

    - the overlap limit sets the fit (``_check_limit``), or fewer points overlap than twice
      the free parameters (a chi^2 with fewer degrees of freedom than parameters fits its
      noise): every free parameter;
    - a free phi_J outside the range of the data's phis (every curve on one branch: nothing
      locates the transition) or pressed against an end of its gap (the curve there, which a
      collapse cannot put phi_J on, or the end of the search): phi_J, and every exponent,
      which is measured from it;
    - alpha or an exponent on a bound of its search (``_BOUNDS``, ``_EXPONENT_BOUNDS``);
    - a bootstrap error as large as that of a value spread evenly over the parameter's whole
      range, (hi - lo) / sqrt(12) (phi_J: the data's phis; the others: their bounds in the
      search): the data say no more than that it lies in the range; or no error where
      replicas were asked for but too few could be fitted;
    - a rate exponent x/alpha whose x or alpha is not determined.
    """
    why: dict[str, str] = {}
    phis = np.concatenate([c.curve_phi for _, c in curves])
    if "phi_J" in free:
        pj, (a, b) = params["phi_J"], interval
        u = (pj - a) / (b - a)
        if not phis.min() < pj < phis.max():
            why["phi_J"] = (f"the fit would put it at {pj:.4g}, outside the data's phi range "
                            f"{phis.min():.4g} .. {phis.max():.4g}: every curve lies on one "
                            "side of it")
        elif min(u - _PHI_MARGIN, 1 - _PHI_MARGIN - u) <= _AT_EDGE:
            edge = a if u < 0.5 else b
            why["phi_J"] = (f"the fit presses it against the curve at phi = {edge:.5g}, a "
                            "bound of its search that a collapse cannot pass")
    if limited:
        for n in free:
            why.setdefault(n, "the overlap limit, not the data, sets it (a third of the points "
                           "must overlap); more rates per phi would free it")
    if n_overlap < 2 * len(free):
        for n in free:
            why.setdefault(n, f"only {n_overlap} points overlap another curve for {len(free)} "
                           "free parameters; a collapse fit needs twice as many")
    for n in free:
        if n == "phi_J" or n in why:
            continue
        lo, hi = _BOUNDS.get(n, _EXPONENT_BOUNDS)
        if min(params[n] - lo, hi - params[n]) <= 1e-6 * (hi - lo):
            edge = lo if params[n] - lo < hi - params[n] else hi
            why[n] = f"at the bound {edge:g} of its search: the data push it beyond"
    ranges = {"phi_J": (float(phis.min()), float(phis.max())), **_BOUNDS}
    for n in free:
        if n in why:
            continue
        lo, hi = ranges.get(n, _EXPONENT_BOUNDS)
        err = errors[n]
        if _spans_range(err, lo, hi):
            why[n] = f"its bootstrap error {_spread_text(err, lo, hi)}"
        elif n_requested > 1 and not math.isfinite(err):
            why[n] = (f"no error: {n_replicas} of {n_requested} bootstrap replicas reached the "
                      "overlap a collapse needs")
    if "phi_J" in why:
        for n in free:
            why.setdefault(n, "measured from phi_J, which the data do not determine")
    for q in quantities:
        source = [n for n in (PHI_EXPONENT[q], "alpha") if n in why]
        if source:
            why[RATE_EXPONENT[q]] = f"{PHI_EXPONENT[q]} / alpha, and {source[0]} is not determined"
    return why


def _search(curves: Sequence[tuple[str, _Curves]], free: Sequence[str],
            fixed: Mapping[str, float], intervals: Sequence[tuple[float, float]],
            starts: Sequence[Mapping[str, float]], n_required: int | None = None
            ) -> tuple[dict[str, float], float, tuple[float, float]]:
    """The best (params, objective, phi_J interval) over the intervals, each searched from
    the starts placed inside it (``_interval_starts``)."""
    best: tuple[dict[str, float], float, tuple[float, float]] = ({}, math.inf, intervals[0])
    for interval in intervals:
        obj = _Objective(curves, free, fixed, interval, n_required)
        inside = ([dict(s) for s in starts] if "phi_J" in fixed else
                  [s for start in starts for s in _interval_starts(start, interval)])
        params, value = obj.minimize(inside)
        if value < best[1]:
            best = (params, value, interval)
    return best


def _check_limit(curves: Sequence[tuple[str, _Curves]], free: Sequence[str],
                 fixed: Mapping[str, float], intervals: Sequence[tuple[float, float]],
                 start: Mapping[str, float],
                 best: tuple[dict[str, float], float, tuple[float, float]]
                 ) -> tuple[dict[str, float], tuple[float, float], bool]:
    """(params, phi_J interval, whether the overlap limit sets them) of a fit found by
    ``_search``. A fit that overlaps no more points than required is searched again with half
    that many required, from its starts and its optimum. Where that search ends on fewer
    overlapping points and a better quality, the limit is active: it, not the data, sets the
    fit. Where it ends on a better optimum that still overlaps enough points (the limit had
    only blocked the way there), that optimum is the fit. Otherwise the fit stays."""
    params, value, interval = best
    need = required_overlap(sum(c.n_points for _, c in curves))
    n_overlap = _joint_chi2(curves, params).n_overlap
    if n_overlap > need or not free:
        return params, interval, False
    moved, moved_value, moved_interval = _search(curves, free, fixed, intervals,
                                                 [start, params], n_required=max(3, need // 2))
    if not moved_value < value * (1 - 1e-6):
        return params, interval, False
    if _joint_chi2(curves, moved).n_overlap >= need:
        return moved, moved_interval, False
    return params, interval, True


def _check_enough(curves: Sequence[tuple[str, _Curves]], n_free: int) -> None:
    for q, c in curves:
        usable = int((c.length >= 2).sum())
        if usable < 3:
            raise InsufficientDataError(
                f"{q}: a collapse needs at least 3 volume fractions with >= 2 rates each; "
                f"the table has {usable}"
            )
    n_points = sum(c.n_points for _, c in curves)
    if n_points < n_free + 3:
        raise InsufficientDataError(
            f"{n_points} points are too few to fit {n_free} collapse parameters"
        )


# --- simple model fits: viscosity and the omega envelope ---------------------------------------

def _bagnold_power(phi: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    return p["B"] * np.abs(p["phi_J"] - phi) ** (-p["beta"])


def _inverse(phi: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    return p["C"] / (p["phi_c"] - phi)


def _omega_power(phi: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    return p["A_w"] * np.abs(phi - p["phi_J"]) ** p["z_phi"]


#: Model name -> (function(phi, params), formula).
MODELS: dict[str, tuple[Callable[[np.ndarray, Mapping[str, float]], np.ndarray], str]] = {
    "power": (_bagnold_power, "B |phi_J - phi|^-beta"),
    "power_beta4": (_bagnold_power, "B |phi_J - phi|^-beta, beta fixed"),
    "inverse": (_inverse, "C / (phi_c - phi)"),
    "inverse_restricted": (_inverse, "C / (phi_c - phi), only phi < phi_c"),
    "omega_power": (_omega_power, "A_w (phi - phi_J)^z_phi"),
}
_AMPLITUDES = ("B", "C", "A_w")  # fitted as logarithms


@dataclass
class ModelFit:
    """A weighted least-squares fit of a model to y(phi), done in log y.

    errors: standard errors from the covariance, scaled by sqrt(chi2/dof) where that exceeds 1.
    at_bound: free parameters that ended on a bound of their allowed range (the model wants to
    go beyond it, e.g. phi_c pressed against the largest phi); aic: chi2 + 2 (free parameters).
    undetermined: the free parameters the data do not determine, with the reason
    (``_model_verdict``); their params and errors are NaN, and ``optimum`` keeps where the
    least squares stopped (the curve ``predict`` draws, not a measurement).
    """

    model: str
    formula: str
    params: dict[str, float]
    errors: dict[str, float]
    fixed: dict[str, float]
    theory: dict[str, float]
    chi2: float
    dof: int
    n_points: int
    at_bound: list[str] = field(default_factory=list)
    undetermined: dict[str, str] = field(default_factory=dict)
    optimum: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def determined(self) -> bool:
        """Whether the data determine every fitted parameter."""
        return not self.undetermined

    @property
    def chi2_per_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def p_value(self) -> float:
        """Probability of a chi2 at least this large if the model were right."""
        return float(chi2_dist.sf(self.chi2, self.dof)) if self.dof > 0 else math.nan

    @property
    def aic(self) -> float:
        return self.chi2 + 2 * (len(self.params) - len(self.fixed))

    def predict(self, phi: np.ndarray) -> np.ndarray:
        """The fitted curve at volume fractions phi (array), at ``optimum``."""
        return MODELS[self.model][0](np.asarray(phi, dtype=float), self.optimum or self.params)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("optimum")
        return to_jsonable({**d, "chi2_per_dof": self.chi2_per_dof, "aic": self.aic,
                            "p_value": self.p_value})


def _fit_model(model: str, phi: np.ndarray, y: np.ndarray, dlog_y: np.ndarray,
               start: Mapping[str, float], fixed: Mapping[str, float],
               bounds: Mapping[str, tuple[float, float]],
               theory: Mapping[str, float]) -> ModelFit:
    """Least squares of (log model - log y) / dlog_y over the parameters not in fixed."""
    fun, formula = MODELS[model]
    free = [n for n in start if n not in fixed]

    def unpack(v: np.ndarray) -> dict[str, float]:
        p = dict(fixed)
        for n, x in zip(free, v, strict=True):
            p[n] = math.exp(x) if n in _AMPLITUDES else float(x)
        return p

    def residuals(v: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            r = (np.log(fun(phi, unpack(v))) - np.log(y)) / dlog_y
        return np.where(np.isfinite(r), r, 1e6)

    v0 = np.array([math.log(start[n]) if n in _AMPLITUDES else start[n] for n in free])
    lo = np.array([bounds.get(n, (-np.inf, np.inf))[0] for n in free])
    hi = np.array([bounds.get(n, (-np.inf, np.inf))[1] for n in free])
    with np.errstate(invalid="ignore"):
        eps = 1e-9 * np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    v0 = np.clip(v0, lo + eps, hi - eps)
    res = least_squares(residuals, v0, bounds=(lo, hi), method="trf", x_scale="jac")
    chi2 = float(np.sum(res.fun**2))
    dof = len(y) - len(free)
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * max(1.0, chi2 / dof if dof > 0 else 1.0)
        sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        sd = np.full(len(free), math.nan)
    params = unpack(res.x)
    errors = {n: float(params[n] * s if n in _AMPLITUDES else s)
              for n, s in zip(free, sd, strict=True)}
    errors.update({n: math.nan for n in fixed})
    tol = 1e-6 * np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    at_bound = [n for n, x, a, b, t in zip(free, res.x, lo, hi, tol, strict=True)
                if x - a <= t or b - x <= t]
    ranges = {n: (float(a), float(b)) for n, a, b in zip(free, lo, hi, strict=True)}
    undetermined = _model_verdict(params, errors, ranges, at_bound)
    return ModelFit(model, formula,
                    {k: math.nan if k in undetermined else v for k, v in params.items()},
                    {k: math.nan if k in undetermined else v for k, v in errors.items()},
                    dict(fixed), {k: v for k, v in theory.items() if k in params}, chi2, dof,
                    len(y), at_bound, undetermined, params)


#: parameters of a model that the others are measured from: where one is not determined,
#: neither are they
_ORIGINS = ("phi_J", "phi_c")


def _model_verdict(params: Mapping[str, float], errors: Mapping[str, float],
                   ranges: Mapping[str, tuple[float, float]], at_bound: Sequence[str]
                   ) -> dict[str, str]:
    """The free parameters of a least-squares model fit (``ranges``: their allowed ranges)
    that the data do not determine, with the reason: one on a bound of its range (the data
    push it beyond), one whose error cannot be computed (a singular covariance: the data do
    not constrain that direction) or spans its whole range (``_spans_range``); and, where
    phi_J or phi_c is not determined, every other free parameter, measured from it."""
    why: dict[str, str] = {}
    for n, (lo, hi) in ranges.items():
        if n in at_bound:
            edge = lo if abs(params[n] - lo) <= abs(hi - params[n]) else hi
            why[n] = f"at the bound {edge:.5g} of its allowed range: the data push it beyond"
        elif not math.isfinite(errors[n]):
            why[n] = "its error cannot be computed: the data do not constrain it"
        elif n not in _AMPLITUDES and _spans_range(errors[n], lo, hi):
            why[n] = f"its error {_spread_text(errors[n], lo, hi)}"
    origin = next((n for n in _ORIGINS if n in why), None)
    if origin is not None:
        why.update({n: f"measured from {origin}, which the data do not determine"
                    for n in ranges if n not in why})
    return why


#: Largest relative error of a plateau value: one known no better than this cannot show
#: that the quantity has stopped moving with the rate (the agreement test alone would pass it).
PLATEAU_MAX_REL_ERR = 0.25
#: Relative tolerance (besides two standard errors) within which rates share a plateau.
PLATEAU_RTOL = 0.1

PLATEAU_COLUMNS = ["phi", "value", "err", "n_rates", "rate", "seeds", "on_plateau", "reason"]


def _rate_means(g: pd.DataFrame, column: str, rel_err_floor: float,
                transform: Callable[[pd.DataFrame], np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rows of one phi as one value per rate, ascending: the mean over the rate's seeds.

    Its error is the larger of the seeds' errors combined (independent runs) and the seeds'
    standard error (their scatter / sqrt(n)), so a rate whose seeds disagree beyond their
    errors is not given the smaller one. Returns rates, values, relative errors, seeds.
    """
    value = transform(g)
    err_col = g[f"{column}_err"].to_numpy(float) if f"{column}_err" in g else \
        np.full(len(g), np.nan)
    rel = _log_errors(g[column].to_numpy(float), err_col, rel_err_floor)
    ok = np.isfinite(value) & (value > 0)
    rates, value, err = g["rate"].to_numpy(float)[ok], value[ok], (value * rel)[ok]
    out_rate, out_value, out_rel, out_seeds = [], [], [], []
    for rate in np.unique(rates):
        at = rates == rate
        v, e, n = value[at], err[at], int(at.sum())
        mean = float(v.mean())
        combined = float(np.sqrt(np.sum(e**2))) / n
        scatter = float(v.std(ddof=1)) / math.sqrt(n) if n > 1 else 0.0
        out_rate.append(rate)
        out_value.append(mean)
        out_rel.append(max(max(combined, scatter) / mean, rel_err_floor))
        out_seeds.append(n)
    return (np.array(out_rate), np.array(out_value), np.array(out_rel),
            np.array(out_seeds, dtype=int))


def _low_rate_plateau(sub: pd.DataFrame, column: str, rtol: float, min_rates: int,
                      rel_err_floor: float, transform: Callable[[pd.DataFrame], np.ndarray],
                      max_rel_err: float = PLATEAU_MAX_REL_ERR) -> pd.DataFrame:
    """Per phi, the rate -> 0 value of transform(rows), whose relative error is that of column.

    The seeds of a rate are averaged first (``_rate_means``). The value is that of the lowest
    rate known to max_rel_err or better (the reference); a phi is on its low-rate plateau
    when every rate below the reference (measured, but too noisy to be the value: a check
    that the plateau goes on) agrees with it within rtol (plus two standard errors), and so
    do enough of its neighbours above it, up to the first that disagrees, that the reference
    and they make min_rates. So a lower rate that agrees never takes a phi off its plateau,
    and a lower rate too noisy to be the value does not put it on one.
    Returns one row per phi, on the plateau or not: columns phi, value, err, n_rates (the
    reference and the agreeing rates above it), rate (the reference's), seeds (at that rate),
    on_plateau and reason (why not; empty when on it).
    """
    rows = []
    for phi, g in sub.groupby("phi"):
        rates, value, dlog, seeds = _rate_means(g, column, rel_err_floor, transform)
        if len(value) == 0:
            continue
        lv = np.log(value)
        precise = np.flatnonzero(dlog <= max_rel_err)
        ref = int(precise[0]) if len(precise) else 0
        agrees = np.abs(lv - lv[ref]) <= rtol + 2 * np.hypot(dlog, dlog[ref])
        below = np.flatnonzero(~agrees[:ref])
        top = ref + 1
        while top < len(lv) and agrees[top]:
            top += 1
        # the rates too noisy to be the value can take a phi off its plateau but not put it
        # on one: only the reference and its agreeing neighbours above it count
        n = top - ref
        reason = ""
        if not len(precise):
            reason = (f"its value at {rates[0]:.2g} is known to {100 * dlog[0]:.3g} % only "
                      f"(at most {100 * max_rel_err:.0f} %)")
        elif len(below):
            i = int(below[0])
            reason = (f"{value[i]:.4g} ± {value[i] * dlog[i]:.2g} at {rates[i]:.2g} against "
                      f"{value[ref]:.4g} ± {value[ref] * dlog[ref]:.2g} at {rates[ref]:.2g}")
        elif n < min_rates:
            reason = (f"{min_rates} rates known to {100 * max_rel_err:.0f} % or better needed, "
                      f"{n} measured" if top == len(lv)
                      else f"{value[top]:.4g} ± {value[top] * dlog[top]:.2g} at "
                      f"{rates[top]:.2g} against {value[ref]:.4g} ± "
                      f"{value[ref] * dlog[ref]:.2g} at {rates[ref]:.2g}")
        rows.append({"phi": float(phi), "value": float(value[ref]),
                     "err": float(value[ref] * dlog[ref]), "n_rates": n,
                     "rate": float(rates[ref]), "seeds": int(seeds[ref]),
                     "on_plateau": not reason, "reason": reason})
    return pd.DataFrame(rows, columns=PLATEAU_COLUMNS)


@dataclass
class ViscosityFit:
    """Result of ``fit_viscosity``: the Bagnold points and the model fits.

    candidates: every phi below phi_J, columns of ``PLATEAU_COLUMNS`` (on_plateau, and the
    reason of those left out); ``points`` are those on their plateau, which the models fit
    (columns phi, value = S/rate^2 as rate -> 0, err, n_rates, rate, seeds), ``left_out``
    the others.
    preferred: of 'power', 'power_beta4', 'inverse' (same points), the lowest AIC; delta_aic:
    AIC - lowest AIC of each. n_beyond_phi_c: rows of the table (any rate) with
    phi_c <= phi < phi_J for the phi_c of 'inverse_restricted', where the viscosity is finite
    although C/(phi_c - phi) would diverge (the paper's argument of Fig. 2(b)); None where
    that phi_c is not determined.
    """

    dim: int
    candidates: pd.DataFrame
    models: dict[str, ModelFit]
    preferred: str
    delta_aic: dict[str, float]
    n_beyond_phi_c: int | None

    @property
    def points(self) -> pd.DataFrame:
        """The candidates on their plateau, without the on_plateau and reason columns."""
        return _on_plateau(self.candidates)

    @property
    def left_out(self) -> pd.DataFrame:
        """The candidates not on their plateau, with the reason."""
        return self.candidates[~self.candidates["on_plateau"].astype(bool)]

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({
            "dim": self.dim, "preferred": self.preferred, "delta_aic": self.delta_aic,
            "n_beyond_phi_c": self.n_beyond_phi_c,
            "models": {k: m.to_dict() for k, m in self.models.items()},
            "points": self.points.to_dict(orient="list"),
            "left_out": self.left_out.to_dict(orient="list"),
        })


def _plateau_points(df: pd.DataFrame, dim: int, column: str, jammed: bool, phi_j: float,
                    rate: float | None, rtol: float, min_rates: int, rel_err_floor: float,
                    transform: Callable[[pd.DataFrame], np.ndarray],
                    max_rel_err: float) -> pd.DataFrame:
    """Every candidate phi on the side of phi_j asked for (``_low_rate_plateau``); with
    ``rate``, the values at that one rate, which claim no plateau."""
    sub = _select(df, dim, [column])
    sub = sub[sub["phi"] > phi_j] if jammed else sub[sub["phi"] < phi_j]
    if rate is not None:
        sub = sub[np.isclose(sub["rate"], rate, rtol=1e-6)]
        min_rates, max_rel_err = 1, math.inf
    return _low_rate_plateau(sub, column, rtol, min_rates, rel_err_floor, transform,
                             max_rel_err)


def _on_plateau(candidates: pd.DataFrame) -> pd.DataFrame:
    pts = candidates[candidates["on_plateau"].astype(bool)]
    return pts.drop(columns=["on_plateau", "reason"]).reset_index(drop=True)


def _left_out_text(candidates: pd.DataFrame) -> str:
    out = candidates[~candidates["on_plateau"].astype(bool)]
    if out.empty:
        return ""
    return " (not on a plateau: " + "; ".join(
        f"phi = {r.phi:.5g}: {r.reason}" for r in out.itertuples()) + ")"


def fit_viscosity(df: pd.DataFrame, dim: int = 2, phi_j: float | None = None,
                  rate: float | None = None, rtol: float = PLATEAU_RTOL, min_rates: int = 2,
                  p_min: float = 0.01, rel_err_floor: float = 1e-3,
                  max_rel_err: float = PLATEAU_MAX_REL_ERR) -> ViscosityFit:
    """Fit the Bagnold coefficient mu/rate = S/rate^2 below phi_J (Fig. 2).

    The points are, per phi < phi_j (default the paper's phi_J), the rate -> 0 plateau of
    S/rate^2: the value of the lowest rate known to max_rel_err or better, with at least
    min_rates rates from it up agreeing with it within rtol, and the noisier rates below it
    agreeing too (the seeds of each rate averaged: ``_low_rate_plateau``), or, with ``rate``, the
    values at that one rate. Models fitted to all these points, and compared by
    AIC: 'power' B |phi_J - phi|^-beta (B, beta, phi_J free), 'power_beta4' (beta fixed at the
    theory's 4) and 'inverse' C / (phi_c - phi) (phi_c free, above every point). Also, as in
    the paper's Fig. 2(b), 'inverse_restricted': C / (phi_c - phi) fitted only to the points
    below phi_c, over the widest range of phi where its p-value is >= p_min (not in the AIC
    comparison: it uses fewer points).
    """
    _check_positive("rtol", rtol)
    _check_positive("max_rel_err", max_rel_err)
    min_rates = _check_int("min_rates", min_rates, 1)
    if not 0 < _check_positive("p_min", p_min) < 1:
        raise ConfigError(f"p_min must be in (0, 1), got {p_min!r}")
    theory = _theory(dim, _select(df, dim, []))
    if phi_j is None and "phi_J" not in theory:
        raise ConfigError(f"no phi_J known for dim = {dim}; pass phi_j")
    phi_sel = float(phi_j if phi_j is not None else theory["phi_J"])
    # Bagnold S/rate^2, or for overdamped / drag data the Newtonian viscosity S/rate
    power = 1 if THEORY_CLASS[table_dynamics(_select(df, dim, []))] == "overdamped" else 2
    candidates = _plateau_points(
        df, dim, "S", False, phi_sel, rate, rtol, min_rates, rel_err_floor,
        lambda g: g["S"].to_numpy(float) / g["rate"].to_numpy(float) ** power, max_rel_err)
    pts = _on_plateau(candidates)
    if len(pts) < 4:
        raise InsufficientDataError(
            f"viscosity fit for dim = {dim} needs >= 4 volume fractions below phi_J with a "
            f"rate-independent S/rate^{power}; found {len(pts)}{_left_out_text(candidates)}"
        )
    phi, y = pts["phi"].to_numpy(float), pts["value"].to_numpy(float)
    dlog = pts["err"].to_numpy(float) / y
    top = float(phi.max())
    span = float(np.ptp(phi))
    above = (top + 1e-6 * max(span, 1e-3), top + 2 * span + 0.05)
    pj0 = phi_sel if above[0] < phi_sel < above[1] else top + 0.25 * span
    beta_th = theory["beta"]
    b0 = float(np.median(y * (pj0 - phi) ** beta_th))
    c0 = float(np.median(y * (pj0 - phi)))
    models = {
        "power": _fit_model("power", phi, y, dlog, {"B": b0, "beta": beta_th, "phi_J": pj0},
                            {}, {"phi_J": above, "beta": (0.0, 50.0)}, theory),
        "power_beta4": _fit_model("power_beta4", phi, y, dlog,
                                  {"B": b0, "beta": beta_th, "phi_J": pj0}, {"beta": beta_th},
                                  {"phi_J": above}, theory),
        "inverse": _fit_model("inverse", phi, y, dlog, {"C": c0, "phi_c": pj0}, {},
                              {"phi_c": above}, {}),
    }
    aic = {k: m.aic for k, m in models.items()}
    best = min(aic, key=aic.__getitem__)
    models["inverse_restricted"] = _fit_inverse_restricted(phi, y, dlog, c0, above[1], p_min)
    phi_c = models["inverse_restricted"].params["phi_c"]
    rows = _select(df, dim, ["S"])
    beyond = (int(((rows["phi"] >= phi_c) & (rows["phi"] < phi_sel) & (rows["S"] > 0)).sum())
              if math.isfinite(phi_c) else None)
    return ViscosityFit(dim, candidates, models, best,
                        {k: v - aic[best] for k, v in aic.items()}, beyond)


def _fit_inverse_restricted(phi: np.ndarray, y: np.ndarray, dlog: np.ndarray, c0: float,
                            phi_max: float, p_min: float) -> ModelFit:
    """C / (phi_c - phi) fitted to the points below phi_c only (phi sorted ascending): for k
    lowest points, phi_c lies between the k-th and the next point. The largest k whose fit has
    p-value >= p_min is taken (else the k of largest p-value)."""
    fits = []
    for k in range(len(phi), 2, -1):
        hi = phi[k] if k < len(phi) else phi_max
        bounds = (phi[k - 1] + 1e-6 * (hi - phi[k - 1]), hi)
        fit = _fit_model("inverse_restricted", phi[:k], y[:k], dlog[:k],
                         {"C": c0, "phi_c": 0.5 * (bounds[0] + bounds[1])}, {},
                         {"phi_c": bounds}, {})
        if fit.p_value >= p_min:
            return fit
        fits.append(fit)
    return max(fits, key=lambda f: f.p_value)


@dataclass
class EnvelopeFit:
    """Result of ``fit_omega_envelope``: points (phi, value = omega as rate -> 0, err, n_rates,
    rate) and the power-law fit omega = A_w (phi - phi_J)^z_phi."""

    dim: int
    points: pd.DataFrame
    fit: ModelFit

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({"dim": self.dim, **self.fit.to_dict(),
                          "points": self.points.to_dict(orient="list")})


def fit_omega_envelope(df: pd.DataFrame, dim: int = 2, phi_j: float | None = None,
                       fit_phi_j: bool = False, rtol: float = PLATEAU_RTOL, min_rates: int = 2,
                       rel_err_floor: float = 1e-3,
                       max_rel_err: float = PLATEAU_MAX_REL_ERR) -> EnvelopeFit:
    """Fit omega ~ A_w (phi - phi_J)^z_phi to the jammed phase's rate -> 0 omega (Fig. 3).

    Points: per phi > phi_j (default the paper's phi_J), the omega of the lowest rate known
    to max_rel_err or better, with at least min_rates rates from it up agreeing with it
    within rtol, and the noisier rates below it agreeing too (the seeds of each rate
    averaged: ``_low_rate_plateau``). phi_J is held fixed
    unless fit_phi_j.
    """
    _check_positive("rtol", rtol)
    _check_positive("max_rel_err", max_rel_err)
    min_rates = _check_int("min_rates", min_rates, 1)
    theory = _theory(dim, _select(df, dim, []))
    if phi_j is None and "phi_J" not in theory:
        raise ConfigError(f"no phi_J known for dim = {dim}; pass phi_j")
    pj = float(phi_j if phi_j is not None else theory["phi_J"])
    candidates = _plateau_points(df, dim, "omega", True, pj, None, rtol, min_rates,
                                 rel_err_floor, lambda g: g["omega"].to_numpy(float),
                                 max_rel_err)
    pts = _on_plateau(candidates)
    need = 4 if fit_phi_j else 3
    if len(pts) < need:
        raise InsufficientDataError(
            f"omega envelope for dim = {dim} needs >= {need} volume fractions above phi_J with "
            f"a rate-independent omega; found {len(pts)}{_left_out_text(candidates)}"
        )
    phi, y = pts["phi"].to_numpy(float), pts["value"].to_numpy(float)
    dlog = pts["err"].to_numpy(float) / y
    bottom, span = float(phi.min()), float(np.ptp(phi))
    z0 = theory["z_phi"]
    start = {"A_w": float(np.median(y / (phi - pj) ** z0)), "z_phi": z0, "phi_J": pj}
    fit = _fit_model("omega_power", phi, y, dlog, start, {} if fit_phi_j else {"phi_J": pj},
                     {"phi_J": (bottom - 2 * span - 0.05, bottom - 1e-6 * max(span, 1e-3)),
                      "z_phi": (-5.0, 5.0)}, theory)
    return EnvelopeFit(dim, pts, fit)
