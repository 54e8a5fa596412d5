"""Scaling theory of Otsuki & Hayakawa (2009): exponents, amplitudes, scaling variables.

Near point J every observable Q in (T, S, omega) obeys

    Q = A_Q |Phi|^a  F_Q,+-( c_Q gammadot / |Phi|^(a/b) ),   Phi = phi - phi_J,

with (a, b) = (x_phi, x_gamma) for T, (y_phi, y_gamma) for S and (z_phi, z_gamma) for omega,
'+' above phi_J and '-' below. All quantities are in the simulation units of docs/model.md
(m = sigma0 = eta = 1, k = 1; rates in eta/m), the only units the paper's amplitudes hold in.

The exponents depend on the dynamics (docs/model.md, "Scaling theory"): ``exponents(delta)``
solves the paper's six relations (inertial dynamics, Bagnold rheology below jamming);
``exponents(delta, dynamics="overdamped", beta=...)`` the relations of overdamped dynamics
(Newtonian rheology below jamming, omega = D zeta / m exactly), which do not close: the
Newtonian viscosity exponent beta must be given (or fitted, ``fit_newtonian_beta``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, root

from shearjam import model
from shearjam.errors import ConfigError, ShearjamError

#: Jamming volume fraction of the default 0.7/0.8/0.9/1.0 mixture, per dimension D.
PHI_J: dict[int, float] = model.PHI_J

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


#: the force-law exponents for which the six relations are solved (the continuation from
#: Delta = 1 reaches machine precision throughout; below 1e-4 it fails, and far above the
#: range the relations' terms overflow)
DELTA_RANGE = (1e-3, 1e3)


def _check_delta(delta: Any) -> float:
    lo, hi = DELTA_RANGE
    if isinstance(delta, bool) or not isinstance(delta, int | float | np.floating | np.integer):
        raise ConfigError(f"delta must be a real number in [{lo:g}, {hi:g}], got {delta!r}")
    d = float(delta)
    if not (math.isfinite(d) and lo <= d <= hi):
        raise ConfigError(f"delta = {delta!r} is outside the allowed range [{lo:g}, {hi:g}]")
    return d


# --- the six relations -------------------------------------------------------------------------

#: dynamics of a run (``RunConfig.dynamics``) -> the class of its scaling theory as gammadot
#: -> 0: a drag makes inertia irrelevant at small rates (Stokes number m gammadot / zeta -> 0)
THEORY_CLASS = {"inertial": "inertial", "drag": "overdamped", "overdamped": "overdamped"}

#: why the overdamped relations leave one exponent free (in errors and docs)
NOT_CLOSED = (
    "with overdamped dynamics the paper's reasoning does not close: omega = D zeta / m "
    "exactly gives z_phi = z_gamma = 0 in place of the density-of-states relation "
    "z_phi = Delta/2, the Bagnold relation (zyx) becomes the Newtonian one and is then implied "
    "by (z_phi) and (z_g), and the mean-free-path relation of the Bagnold regime has no "
    "counterpart, so one exponent is free; give the Newtonian viscosity exponent beta "
    "(S/gammadot ~ |Phi|^-beta below phi_J), e.g. fitted with fit_newtonian_beta")


def _check_dynamics(dynamics: Any) -> str:
    if dynamics not in THEORY_CLASS:
        raise ConfigError(f"dynamics must be one of {', '.join(THEORY_CLASS)}, got "
                          f"{dynamics!r}")
    return THEORY_CLASS[dynamics]


def _check_beta(beta: Any) -> float:
    if beta is None:
        raise ConfigError(f"beta is required: {NOT_CLOSED}")
    if isinstance(beta, bool) or not isinstance(beta, int | float | np.floating | np.integer) \
            or not (math.isfinite(float(beta)) and float(beta) > 0):
        raise ConfigError(f"beta must be a real number > 0 (the Newtonian viscosity "
                          f"exponent), got {beta!r}")
    return float(beta)


def overdamped_relations(v: np.ndarray, delta: float, beta: float) -> np.ndarray:
    """Residuals of the relations of overdamped dynamics at v = (x_phi, x_gamma, y_phi,
    y_gamma, z_phi, z_gamma); shape (7,): (z_phi) and (z_g) as in the paper; the Newtonian
    (zyx), z_phi = y_phi (1 - 1/y_gamma) - x_phi (1 - 2/x_gamma); y_phi = Delta;
    z_phi = 0 and z_gamma = 0 (omega = D zeta / m); and the closure by the viscosity exponent,
    y_phi / y_gamma - y_phi = beta. Only six are independent ((zyx) follows from (z_phi) and
    (z_g) when z_phi = z_gamma = 0)."""
    xp, xg, yp, yg, zp, zg = v
    return np.array([
        zp - (yp - xp * (1 - 1 / xg)),
        zp - (yp * (1 - 1 / yg) - xp * (1 - 2 / xg)),
        zg - (yg - xg + 1),
        yp - delta,
        zp,
        zg,
        yp / yg - yp - beta,
    ])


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


def exponents(delta: float = 1.0, dynamics: str = "inertial",
              beta: float | None = None) -> Exponents:
    """The six exponents for contact law k delta^Delta and the given dynamics.

    delta: the force-law exponent Delta > 0 (1: linear spring, 1.5: Hertz).
    dynamics: "inertial" (the paper's six relations, solved numerically; ``beta`` must not
        be given), "overdamped" or "drag" (the overdamped relations: they leave one exponent
        free, so ``beta``, the Newtonian viscosity exponent S/gammadot ~ |Phi|^-beta below
        phi_J, is required; "drag" tends to overdamped dynamics as gammadot -> 0). Then
        y_phi = Delta, y_gamma = Delta/(Delta + beta), x_gamma = 1 + y_gamma,
        x_phi = 2 Delta + beta, z_phi = z_gamma = 0.
    """
    d = _check_delta(delta)
    if _check_dynamics(dynamics) == "inertial":
        if beta is not None:
            raise ConfigError("beta is not an input of the inertial theory (its six relations "
                              "fix every exponent: the Bagnold beta is 4); leave it out")
        return Exponents(*_solve(d))
    b = _check_beta(beta)
    yg = d / (d + b)
    v = np.array([2 * d + b, 1 + yg, d, yg, 0.0, 0.0])
    if np.max(np.abs(overdamped_relations(v, d, b))) > 1e-12 * max(1.0, d + b):
        raise ShearjamError(f"the overdamped relations fail for delta = {d}, beta = {b}")
    return Exponents(*(float(x) for x in v))


def closed_form_exponents(delta: float = 1.0) -> Exponents:
    """The paper's closed forms, eq. (g-exponents): a check on ``exponents``."""
    d = _check_delta(delta)
    return Exponents(2 + d, (2 * d + 4) / (d + 4), d, 2 * d / (d + 4), d / 2, d / (d + 4))


def derived_exponents(exps: Exponents, dynamics: str = "inertial") -> dict[str, float]:
    """Predicted consequences, as power-law exponents.

    With dynamics "overdamped" or "drag": newtonian_viscosity, mu = S/gammadot ~ |Phi|^value
    below phi_J (-beta), instead of bagnold_viscosity, and the same others.
    bagnold_viscosity: mu/gammadot = S/gammadot^2 ~ |Phi|^value below phi_J (-4 for any Delta);
    omega_jammed: omega ~ Phi^value as gammadot -> 0 above phi_J;
    T_critical, S_critical, omega_critical: Q ~ gammadot^value at phi_J;
    viscosity_plateau: S/gammadot^2 ~ gammadot^value at phi_J.
    """
    if _check_dynamics(dynamics) == "overdamped":
        return {
            "newtonian_viscosity": exps.y_phi * (1 - 1 / exps.y_gamma),
            "omega_jammed": exps.z_phi,
            "T_critical": exps.x_gamma,
            "S_critical": exps.y_gamma,
            "omega_critical": exps.z_gamma,
            "viscosity_plateau": exps.y_gamma - 1,
        }
    return {
        "bagnold_viscosity": exps.y_phi * (1 - 2 / exps.y_gamma),
        "omega_jammed": exps.z_phi,
        "T_critical": exps.x_gamma,
        "S_critical": exps.y_gamma,
        "omega_critical": exps.z_gamma,
        "viscosity_plateau": exps.y_gamma - 2,
    }


# --- scaling functions -------------------------------------------------------------------------

def scaling_limits(exps: Exponents, dynamics: str = "inertial") -> dict[str, dict[str, float]]:
    """Power-law limits of the scaling functions F(x) ~ x^p.

    Returns {quantity: {"-": p as x -> 0 below phi_J, "+": p as x -> 0 above phi_J,
    "inf": p as x -> inf (either branch)}} for quantities 'T', 'S', 'omega'. The small-x limits
    have unit prefactor (T_-, S_- -> x^2, W_- -> x; T_+ -> x, S_+, W_+ -> 1). With overdamped
    (or drag) dynamics the unjammed limits are Newtonian: S_- -> x, T_- -> x^2, W_- -> 1.
    """
    if _check_dynamics(dynamics) == "overdamped":
        return {
            "T": {"-": 2.0, "+": 1.0, "inf": exps.x_gamma},
            "S": {"-": 1.0, "+": 0.0, "inf": exps.y_gamma},
            "omega": {"-": 0.0, "+": 0.0, "inf": exps.z_gamma},
        }
    return {
        "T": {"-": 2.0, "+": 1.0, "inf": exps.x_gamma},
        "S": {"-": 2.0, "+": 0.0, "inf": exps.y_gamma},
        "omega": {"-": 1.0, "+": 0.0, "inf": exps.z_gamma},
    }


def model_scaling_function(x: np.ndarray, quantity: str, branch: str,
                           exps: Exponents, dynamics: str = "inertial") -> np.ndarray:
    """A simple crossover function with the theory's limits (for synthetic data and guides).

    F(x) = x^p0 (1 + x)^(pinf - p0): ~ x^p0 as x -> 0 and ~ x^pinf as x -> inf, with p0 and
    pinf from ``scaling_limits``. x: array of scaling variables (> 0); branch: '+' or '-'.
    """
    if branch not in ("+", "-"):
        raise ConfigError(f"branch must be '+' or '-', got {branch!r}")
    _quantity(quantity)
    limits = scaling_limits(exps, dynamics)[quantity]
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


def table_friction(df: pd.DataFrame) -> float | None:
    """The single friction coefficient of a table: None for frictionless rows (no
    'contact_law' column, or "power_law"), else the 'mu' of its rows with friction (a law
    with rotations: ``model.LAWS``). A table that mixes laws, sliding rules or friction
    coefficients is refused: the scaling forms hold for one law at fixed mu, each with its
    own phi_J."""
    if "contact_law" not in df.columns or len(df) == 0:
        return None
    law = df["contact_law"].fillna("power_law").astype(str)
    frictional = law.map(lambda name: name in model.LAWS and model.has_rotations(name))
    if not frictional.any():
        return None
    rule = (df["slide_rule"].fillna("spring").astype(str) if "slide_rule" in df.columns
            else pd.Series("spring", index=df.index))
    pairs = zip(law[frictional], rule[frictional], strict=True)
    kinds = sorted({f"{name}, slide_rule {r}" for name, r in pairs})
    mus = sorted(set(df.loc[frictional, "mu"].astype(float)))
    if not frictional.all() or len(mus) > 1 or len(kinds) > 1:
        kinds = ((["frictionless"] if not frictional.all() else []) + kinds
                 + [f"mu = {m:g}" for m in mus])
        raise ConfigError(f"the table mixes contact laws ({'; '.join(kinds)}); select one "
                          "law, sliding rule and friction coefficient (columns contact_law, "
                          "slide_rule, mu) before analysing")
    return mus[0]


def table_delta(df: pd.DataFrame) -> float:
    """The single force-law exponent Delta of a table (1 when it has no 'delta' column).
    Every analysis reads Delta here, so this also refuses a table that mixes contact laws
    (``table_friction``)."""
    table_friction(df)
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


def table_dynamics(df: pd.DataFrame) -> str:
    """The single dynamics of a table ("inertial" when it has no 'dynamics' column)."""
    if "dynamics" not in df.columns or len(df) == 0:
        return "inertial"
    values = sorted(set(df["dynamics"].fillna("inertial").astype(str)))
    if len(values) > 1:
        raise ConfigError(f"the table mixes dynamics {values}; select one before analysing")
    _check_dynamics(values[0])
    return values[0]


def fit_newtonian_beta(df: pd.DataFrame, dim: int, phi_j: float | None = None) -> float:
    """The Newtonian viscosity exponent beta of a table, for the overdamped theory: a
    straight-line fit of log(S / rate) against log(phi_J - phi) at the lowest rate of each
    phi below phi_J (phi_J fixed, default the paper's). Needs 3 volume fractions below phi_J."""
    phi_j = phi_j_for(dim, phi_j)
    sub = df[(df["dim"] == dim) & (df["phi"] < phi_j) & (df["rate"] > 0)]
    if "viscosity" in sub.columns:
        sub = sub.assign(_viscosity=sub["viscosity"])
    else:
        sub = sub.assign(_viscosity=sub["S"] / sub["rate"])
    low = sub.sort_values("rate").groupby("phi", as_index=False).first()
    low = low[np.isfinite(low["_viscosity"]) & (low["_viscosity"] > 0)]
    if len(low) < 3:
        raise ConfigError(f"fitting beta for dim = {dim} needs >= 3 volume fractions below "
                          f"phi_J = {phi_j} with a positive S; found {len(low)}: pass beta")
    slope = np.polyfit(np.log(phi_j - low["phi"].to_numpy(float)),
                       np.log(low["_viscosity"].to_numpy(float)), 1)[0]
    if not slope < 0:
        raise ConfigError(f"the viscosity of dim = {dim} does not grow towards phi_J = {phi_j}"
                          f" (slope {slope:.3g}); pass beta")
    return float(-slope)


def table_exponents(df: pd.DataFrame, beta: float | None = None,
                    dim: int | None = None) -> Exponents:
    """The theory's exponents for the data of a table: its Delta and its dynamics (for
    overdamped or drag data with ``beta``, or beta fitted by ``fit_newtonian_beta`` of the
    table's (single, or given) dimension)."""
    delta = table_delta(df)
    dynamics = table_dynamics(df)
    if THEORY_CLASS[dynamics] == "inertial":
        return exponents(delta)
    if beta is None:
        dims = sorted(int(d) for d in pd.unique(df["dim"])) if dim is None else [dim]
        beta = float(np.mean([fit_newtonian_beta(df, d) for d in dims]))
    return exponents(delta, dynamics, beta)


def scale(df: pd.DataFrame, phi_j: float | dict[int, float] | None = None,
          exps: Exponents | None = None,
          amplitudes: Amplitudes | dict[int, Amplitudes] | None = None) -> pd.DataFrame:
    """Add the scaling variables of Fig. 1 to a summary table (a copy is returned).

    Added columns: Phi = phi - phi_J; branch '+' (Phi > 0), '-' (Phi < 0) or '0' (Phi = 0, where
    the scaled values are NaN); for each of T, S, omega present, x_Q = c_Q rate / |Phi|^(a/b) and
    y_Q = Q / (A_Q |Phi|^a) (suffix Q = T, S, w), plus y_Q_err when Q_err is present.
    phi_j, amplitudes: one value or a dict by dimension; default the paper's (unit amplitudes
    for a dimension the paper lacks). exps: default ``exponents(delta)`` of each row's delta
    (``table_exponents`` for overdamped or drag data: beta fitted from the table).
    """
    for col in ("dim", "phi", "rate"):
        if col not in df.columns:
            raise ConfigError(f"the table needs a {col!r} column; it has {list(df.columns)}")
    out = df.copy()
    out["Phi"] = np.nan
    out["branch"] = "0"
    deltas = out["delta"].fillna(1.0) if "delta" in out.columns else pd.Series(1.0, out.index)
    if exps is None and THEORY_CLASS[table_dynamics(out)] != "inertial":
        exps = table_exponents(out)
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
            # (overdamped omega: z_gamma = 0, omega is a constant and has no scaling variable)
            out.loc[idx, f"x_{suffix}"] = c * rate / absphi ** (a / b) if b else np.nan
            out.loc[idx, f"y_{suffix}"] = out.loc[idx, q].to_numpy(float) / denom
            if f"{q}_err" in out.columns:
                out.loc[idx, f"y_{suffix}_err"] = out.loc[idx, f"{q}_err"].to_numpy(float) / denom
    return out


def synthetic_table(dim: int = 2, phis: Any = None, rates: Any = None, delta: float = 1.0,
                    noise: float = 0.02, phi_j: float | None = None,
                    exps: Exponents | None = None, amplitudes: Amplitudes | None = None,
                    n: int = 2000, seed: int = 0, dynamics: str = "inertial") -> pd.DataFrame:
    """A summary table made from the scaling forms with ``model_scaling_function`` (for tests,
    demos and checking an analysis pipeline).

    Each of T, S and omega is drawn independently with multiplicative log-normal noise of
    relative size ``noise`` (also reported as its error); omega is therefore not exactly
    gammadot S / (n T). phis: volume fractions (default 6 on each side of phi_J); rates: shear
    rates (default 5e-7 ... 5e-4, 7 values). dynamics: the limits of the scaling functions
    (``scaling_limits``); overdamped tables need ``exps`` and get a 'dynamics' column.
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
                if b == 0:  # a constant (overdamped omega)
                    value = A * abs(Phi) ** a
                else:
                    x = c * rate / abs(Phi) ** (a / b)
                    value = A * abs(Phi) ** a * float(
                        model_scaling_function(x, q, branch, exps, dynamics))
                row[q] = value * math.exp(noise * rng.standard_normal())
                row[f"{q}_err"] = noise * row[q]
            rows.append(row)
    df = pd.DataFrame(rows)
    for col in ("P", "Z"):
        df[col] = np.nan
        df[f"{col}_err"] = np.nan
    df["viscosity"] = df["S"] / df["rate"]
    df["energy_balance"] = 1.0
    if dynamics != "inertial":
        df["dynamics"] = dynamics
    return df
