"""Scaling theory of Otsuki & Hayakawa (2009): exponents, amplitudes, scaling variables.

Near point J every observable Q in (T, S, omega) obeys

    Q = A_Q |Phi|^a  F_Q,+-( c_Q gammadot / |Phi|^(a/b) ),   Phi = phi - phi_J,

with (a, b) = (x_phi, x_gamma) for T, (y_phi, y_gamma) for S and (z_phi, z_gamma) for omega,
'+' above phi_J and '-' below. All quantities are in the simulation units of docs/model.md
(m = sigma0 = eta = 1, k = 1; rates in eta/m), the only units the paper's amplitudes hold in.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, root

from shearjam.errors import ConfigError, ShearjamError

#: Jamming volume fraction of the default 0.7/0.8/0.9/1.0 mixture, per dimension D.
PHI_J: dict[int, float] = {2: 0.84285, 3: 0.64455, 4: 0.4615}

#: Observables of the scaling analysis: table column -> (phi exponent, rate exponent,
#: rate amplitude, amplitude, suffix of the scaled columns).
QUANTITIES: dict[str, tuple[str, str, str, str, str]] = {
    "T": ("x_phi", "x_gamma", "t", "A_T", "T"),
    "S": ("y_phi", "y_gamma", "s", "A_S", "S"),
    "omega": ("z_phi", "z_gamma", "w", "A_w", "w"),
}


@dataclass(frozen=True)
class Exponents:
    """The six critical exponents of T, S and omega (dimensionless)."""

    x_phi: float
    x_gamma: float
    y_phi: float
    y_gamma: float
    z_phi: float
    z_gamma: float

    @property
    def alpha(self) -> float:
        """Slowing-down exponent x_phi / x_gamma (= y_phi/y_gamma = z_phi/z_gamma in theory)."""
        return self.x_phi / self.x_gamma

    def as_dict(self) -> dict[str, float]:
        """The six exponents and alpha, by name."""
        return {**asdict(self), "alpha": self.alpha}

    def of(self, quantity: str) -> tuple[float, float]:
        """(phi exponent, rate exponent) of quantity 'T', 'S' or 'omega'."""
        phi_name, rate_name, *_ = _quantity(quantity)
        return getattr(self, phi_name), getattr(self, rate_name)


@dataclass(frozen=True)
class Amplitudes:
    """Amplitudes (t_D, A_T, s_D, A_S, w_D, A_w) of the scaling forms, in simulation units."""

    t: float
    A_T: float
    s: float
    A_S: float
    w: float
    A_w: float

    def of(self, quantity: str) -> tuple[float, float]:
        """(rate amplitude, amplitude) of quantity 'T', 'S' or 'omega'."""
        _, _, rate_name, amp_name, _ = _quantity(quantity)
        return getattr(self, rate_name), getattr(self, amp_name)


#: The paper's fitted amplitudes, per dimension D.
PAPER_AMPLITUDES: dict[int, Amplitudes] = {
    2: Amplitudes(0.0125, 7.17, 0.025, 0.035, 0.05, 0.3),
    3: Amplitudes(0.01385, 2.527, 0.03, 0.04, 0.065, 0.65),
    4: Amplitudes(0.015, 1.6275, 0.03, 0.06, 0.06, 1.0),
}

#: Used by ``scale`` for a dimension without paper amplitudes (they only shift the curves).
UNIT_AMPLITUDES = Amplitudes(1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def _quantity(quantity: str) -> tuple[str, str, str, str, str]:
    try:
        return QUANTITIES[quantity]
    except KeyError:
        raise ConfigError(
            f"quantity must be one of {', '.join(QUANTITIES)}; got {quantity!r}"
        ) from None


def _check_delta(delta: Any) -> float:
    if isinstance(delta, bool) or not isinstance(delta, int | float | np.floating | np.integer):
        raise ConfigError(f"delta must be a real number > 0, got {delta!r}")
    d = float(delta)
    if not (math.isfinite(d) and d > 0):
        raise ConfigError(f"delta = {delta!r} is outside the allowed range (0, inf)")
    return d


# --- the six relations -------------------------------------------------------------------------

def relations(v: np.ndarray, delta: float) -> np.ndarray:
    """Residuals of the paper's six relations at v = (x_phi, x_gamma, y_phi, y_gamma, z_phi,
    z_gamma): eqs. (z_phi), (zyx), (z_g), (y_p), (z_p) and (bag); shape (6,)."""
    xp, xg, yp, yg, zp, zg = v
    return np.array([
        zp - (yp - xp * (1 - 1 / xg)),
        zp * (1 - 1 / zg) - (yp * (1 - 2 / yg) - xp * (1 - 2 / xg)),
        zg - (yg - xg + 1),
        yp - delta,
        zp - delta / 2,
        zp * (1 - 1 / zg) - xp * (1 - 2 / xg) / 2 + 1,
    ])


def _relations_jacobian(v: np.ndarray, delta: float) -> np.ndarray:
    """d relations / d v, shape (6, 6)."""
    xp, xg, yp, yg, zp, zg = v
    return np.array([
        [1 - 1 / xg, xp / xg**2, -1, 0, 1, 0],
        [1 - 2 / xg, 2 * xp / xg**2, -(1 - 2 / yg), -2 * yp / yg**2, 1 - 1 / zg, zp / zg**2],
        [0, 1, 0, -1, 0, 1],
        [0, 0, 1, 0, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [-(1 - 2 / xg) / 2, -xp / xg**2, 0, 0, 1 - 1 / zg, zp / zg**2],
    ])


def _solve_at(delta: float, guess: np.ndarray) -> np.ndarray:
    """Solve the six relations from a guess.

    The solution is a double root (the Jacobian is singular there), so Newton-type solvers stop
    at ~1e-7 accuracy. A second stage solves the relations together with det(Jacobian) = 0, for
    which the root is simple, and reaches machine precision.
    """
    first = root(relations, guess, args=(delta,), jac=_relations_jacobian, method="lm")

    def augmented(v: np.ndarray) -> np.ndarray:
        return np.append(relations(v, delta), np.linalg.det(_relations_jacobian(v, delta)))

    polished = least_squares(augmented, first.x, method="lm", xtol=1e-15, ftol=1e-15,
                             gtol=1e-15)
    return polished.x


@lru_cache(maxsize=256)
def _solve(delta: float) -> tuple[float, ...]:
    # Continuation in log(delta) from delta = 1, where a generic start converges.
    steps = max(1, math.ceil(abs(math.log(delta)) / math.log(1.5)))
    v = np.array([2.0, 1.5, 1.0, 0.5, 0.5, 0.5])
    for d in np.geomspace(1.0, delta, steps + 1):
        v = _solve_at(float(d), v)
    scale = max(1.0, delta)
    if not np.all(np.isfinite(v)) or np.max(np.abs(relations(v, delta))) > 1e-9 * scale:
        raise ShearjamError(f"the exponent relations could not be solved for delta = {delta}")
    return tuple(float(x) for x in v)


def exponents(delta: float = 1.0) -> Exponents:
    """The six exponents for contact law k delta^Delta, found by solving the six relations.

    delta: the force-law exponent Delta > 0 (1: linear spring, 1.5: Hertz).
    """
    return Exponents(*_solve(_check_delta(delta)))


def closed_form_exponents(delta: float = 1.0) -> Exponents:
    """The paper's closed forms, eq. (g-exponents): a check on ``exponents``."""
    d = _check_delta(delta)
    return Exponents(2 + d, (2 * d + 4) / (d + 4), d, 2 * d / (d + 4), d / 2, d / (d + 4))


def derived_exponents(exps: Exponents) -> dict[str, float]:
    """Predicted consequences, as power-law exponents.

    bagnold_viscosity: mu/gammadot = S/gammadot^2 ~ |Phi|^value below phi_J (-4 for any Delta);
    omega_jammed: omega ~ Phi^value as gammadot -> 0 above phi_J;
    T_critical, S_critical, omega_critical: Q ~ gammadot^value at phi_J;
    viscosity_plateau: S/gammadot^2 ~ gammadot^value at phi_J.
    """
    return {
        "bagnold_viscosity": exps.y_phi * (1 - 2 / exps.y_gamma),
        "omega_jammed": exps.z_phi,
        "T_critical": exps.x_gamma,
        "S_critical": exps.y_gamma,
        "omega_critical": exps.z_gamma,
        "viscosity_plateau": exps.y_gamma - 2,
    }


# --- scaling functions -------------------------------------------------------------------------

def scaling_limits(exps: Exponents) -> dict[str, dict[str, float]]:
    """Power-law limits of the scaling functions F(x) ~ x^p.

    Returns {quantity: {"-": p as x -> 0 below phi_J, "+": p as x -> 0 above phi_J,
    "inf": p as x -> inf (either branch)}} for quantities 'T', 'S', 'omega'. The small-x limits
    have unit prefactor (T_-, S_- -> x^2, W_- -> x; T_+ -> x, S_+, W_+ -> 1).
    """
    return {
        "T": {"-": 2.0, "+": 1.0, "inf": exps.x_gamma},
        "S": {"-": 2.0, "+": 0.0, "inf": exps.y_gamma},
        "omega": {"-": 1.0, "+": 0.0, "inf": exps.z_gamma},
    }


def model_scaling_function(x: np.ndarray, quantity: str, branch: str,
                           exps: Exponents) -> np.ndarray:
    """A simple crossover function with the theory's limits (for synthetic data and guides).

    F(x) = x^p0 (1 + x)^(pinf - p0): ~ x^p0 as x -> 0 and ~ x^pinf as x -> inf, with p0 and
    pinf from ``scaling_limits``. x: array of scaling variables (> 0); branch: '+' or '-'.
    """
    if branch not in ("+", "-"):
        raise ConfigError(f"branch must be '+' or '-', got {branch!r}")
    _quantity(quantity)
    limits = scaling_limits(exps)[quantity]
    p0, pinf = limits[branch], limits["inf"]
    x = np.asarray(x, dtype=float)
    return x**p0 * (1 + x) ** (pinf - p0)


# --- scaling of a summary table ----------------------------------------------------------------

def _per_dim(value: Any, dim: int, default: dict[int, Any]) -> Any:
    """value for dimension dim: a dict entry, a scalar, or the default's entry (may be None)."""
    if value is None:
        return default.get(dim)
    if isinstance(value, dict):
        return value.get(dim, default.get(dim))
    return value


def phi_j_for(dim: int, phi_j: float | dict[int, float] | None = None) -> float:
    """phi_J to use for dimension dim: the given value (or per-dimension dict), else the paper's."""
    value = _per_dim(phi_j, dim, PHI_J)
    if value is None:
        raise ConfigError(
            f"no phi_J known for dim = {dim}; pass phi_j (known for dim in {sorted(PHI_J)})"
        )
    return float(value)


def table_delta(df: pd.DataFrame) -> float:
    """The single force-law exponent Delta of a table (1 when it has no 'delta' column)."""
    if "delta" not in df.columns or len(df) == 0:
        return 1.0
    values = np.unique(df["delta"].dropna().to_numpy(dtype=float))
    if len(values) == 0:
        return 1.0
    if len(values) > 1:
        raise ConfigError(
            f"the table mixes delta values {values.tolist()}; select one delta before analysing"
        )
    return _check_delta(float(values[0]))


def scale(df: pd.DataFrame, phi_j: float | dict[int, float] | None = None,
          exps: Exponents | None = None,
          amplitudes: Amplitudes | dict[int, Amplitudes] | None = None) -> pd.DataFrame:
    """Add the scaling variables of Fig. 1 to a summary table (a copy is returned).

    Added columns: Phi = phi - phi_J; branch '+' (Phi > 0), '-' (Phi < 0) or '0' (Phi = 0, where
    the scaled values are NaN); for each of T, S, omega present, x_Q = c_Q rate / |Phi|^(a/b) and
    y_Q = Q / (A_Q |Phi|^a) (suffix Q = T, S, w), plus y_Q_err when Q_err is present.
    phi_j, amplitudes: one value or a dict by dimension; default the paper's (unit amplitudes
    for a dimension the paper lacks). exps: default ``exponents(delta)`` of each row's delta.
    """
    for col in ("dim", "phi", "rate"):
        if col not in df.columns:
            raise ConfigError(f"the table needs a {col!r} column; it has {list(df.columns)}")
    out = df.copy()
    out["Phi"] = np.nan
    out["branch"] = "0"
    deltas = out["delta"].fillna(1.0) if "delta" in out.columns else pd.Series(1.0, out.index)
    for (dim, delta), idx in out.groupby([out["dim"].astype(int), deltas]).groups.items():
        e = exps if exps is not None else exponents(float(delta))
        amp = _per_dim(amplitudes, int(dim), PAPER_AMPLITUDES) or UNIT_AMPLITUDES
        Phi = out.loc[idx, "phi"].to_numpy(float) - phi_j_for(int(dim), phi_j)
        absphi = np.where(Phi == 0, np.nan, np.abs(Phi))
        rate = out.loc[idx, "rate"].to_numpy(float)
        out.loc[idx, "Phi"] = Phi
        out.loc[idx, "branch"] = np.where(Phi > 0, "+", np.where(Phi < 0, "-", "0"))
        for q in QUANTITIES:
            if q not in out.columns:
                continue
            a, b = e.of(q)
            c, A = amp.of(q)
            suffix = QUANTITIES[q][4]
            denom = A * absphi**a
            out.loc[idx, f"x_{suffix}"] = c * rate / absphi ** (a / b)
            out.loc[idx, f"y_{suffix}"] = out.loc[idx, q].to_numpy(float) / denom
            if f"{q}_err" in out.columns:
                out.loc[idx, f"y_{suffix}_err"] = out.loc[idx, f"{q}_err"].to_numpy(float) / denom
    return out


def synthetic_table(dim: int = 2, phis: Any = None, rates: Any = None, delta: float = 1.0,
                    noise: float = 0.02, phi_j: float | None = None,
                    exps: Exponents | None = None, amplitudes: Amplitudes | None = None,
                    n: int = 2000, seed: int = 0) -> pd.DataFrame:
    """A summary table made from the scaling forms with ``model_scaling_function`` (for tests,
    demos and checking an analysis pipeline).

    Each of T, S and omega is drawn independently with multiplicative log-normal noise of
    relative size ``noise`` (also reported as its error); omega is therefore not exactly
    gammadot S / (n T). phis: volume fractions (default 6 on each side of phi_J); rates: shear
    rates (default 5e-7 ... 5e-4, 7 values).
    """
    phi_j = phi_j_for(dim, phi_j)
    exps = exps or exponents(delta)
    amp = amplitudes or PAPER_AMPLITUDES.get(dim, UNIT_AMPLITUDES)
    if phis is None:
        offsets = np.array([0.002, 0.004, 0.008, 0.015, 0.025, 0.04])
        phis = np.concatenate([phi_j - offsets[::-1], phi_j + offsets])
    rates = np.geomspace(5e-7, 5e-4, 7) if rates is None else np.asarray(rates, dtype=float)
    rng = np.random.default_rng(seed)
    rows = []
    for phi in np.asarray(phis, dtype=float):
        Phi = phi - phi_j
        branch = "+" if Phi > 0 else "-"
        for rate in rates:
            row: dict[str, Any] = {"dim": dim, "n": n, "phi": phi, "rate": rate,
                                   "delta": delta, "seed": seed}
            for q in QUANTITIES:
                a, b = exps.of(q)
                c, A = amp.of(q)
                x = c * rate / abs(Phi) ** (a / b)
                value = A * abs(Phi) ** a * float(model_scaling_function(x, q, branch, exps))
                row[q] = value * math.exp(noise * rng.standard_normal())
                row[f"{q}_err"] = noise * row[q]
            rows.append(row)
    df = pd.DataFrame(rows)
    for col in ("P", "Z"):
        df[col] = np.nan
        df[f"{col}_err"] = np.nan
    df["mu"] = df["S"] / df["rate"]
    df["energy_balance"] = 1.0
    return df
