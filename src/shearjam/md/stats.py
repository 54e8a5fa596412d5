"""Steady-state means with standard errors that account for time correlation.

Blocking analysis (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)): consecutive pairs of
samples are averaged repeatedly; the naive standard error of the blocked series grows until the
blocks are longer than the correlation time, then stays on a plateau.

A run of a few dozen correlation times reaches that plateau only at levels with too few blocks
to use, so the naive errors of the usable levels still lie below it (by a factor of about 1.3
at 50 correlation times). The error reported is therefore the plateau's height extrapolated
from the largest usable levels: their naive errors are fitted by those of a process with one
exponential correlation time, whose error of the mean over the whole series is known in closed
form. The reported error is never less than the plateau rule of Flyvbjerg & Petersen gives,
nor more than twice the largest usable naive error. ``converged`` says whether the data
themselves reached the plateau; if not, the error may still be low (measure longer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: fewest blocks a level may have to count as an error estimate
MIN_BLOCKS = 16
#: how many of the largest usable blocking levels the plateau extrapolation fits
FIT_LEVELS = 4
#: the extrapolated error is at most this many times the largest naive error of a usable
#: level: a series only a few correlation times long cannot say how far its plateau lies
MAX_EXTRAPOLATION = 2.0
#: lag-one correlations of the exponential correlation times (1e-2 .. 1e7 samples) the
#: extrapolation chooses from, as a column for broadcasting against the levels
_FIT_RHO = np.exp(-1.0 / np.logspace(-2.0, 7.0, 361))[:, None]


@dataclass(frozen=True)
class Estimate:
    """Mean, standard error, effective number of independent samples, and whether the
    blocking curve reached a plateau (False: the error is extrapolated and may still be low;
    measure longer)."""

    mean: float
    err: float
    n_eff: float
    converged: bool


def blocking_levels(series: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Naive standard error and number of blocks at each blocking level."""
    x = np.asarray(series, float)
    errs, blocks = [], []
    while x.size >= 2:
        errs.append(np.std(x, ddof=1) / np.sqrt(x.size))
        blocks.append(x.size)
        m = x.size // 2
        x = 0.5 * (x[: 2 * m : 2] + x[1 : 2 * m : 2])
    return np.asarray(errs), np.asarray(blocks)


def _mean_variance_factor(rho: np.ndarray, size: np.ndarray) -> np.ndarray:
    """size * Var(mean of size samples) / variance, for an AR(1) process with lag-one
    correlation rho (correlation time -1/ln rho); broadcasts over rho and size."""
    return (1.0 + rho) / (1.0 - rho) - 2.0 * rho * (1.0 - rho**size) / (size * (1.0 - rho) ** 2)


def _extrapolated_error(errs: np.ndarray, blocks: np.ndarray, n: int) -> float:
    """The error of the mean of n samples from the AR(1) process whose expected naive
    blocking errors best match ``errs`` (levels with ``blocks`` blocks of 2**level samples).

    For each trial correlation time the variance follows in closed form (least squares in
    the ratio measured / expected naive variance, every level weighted alike); the time with
    the smallest misfit wins. The expected naive variance at a level accounts for the
    subtraction of the sample mean, which is what biases short series low."""
    levels = np.arange(errs.size)[-FIT_LEVELS:]
    size = 2.0 ** levels
    nb = blocks[-FIT_LEVELS:].astype(float)
    rho = _FIT_RHO
    used = nb * size  # samples a level averages (the odd one of each halving is dropped)
    per_level = (_mean_variance_factor(rho, size) / size
                 - _mean_variance_factor(rho, used) / used) / (nb - 1.0)
    ratio = errs[-FIT_LEVELS:] ** 2 / per_level  # estimates of the variance, per level
    inv_var = ratio.sum(axis=1) / (ratio * ratio).sum(axis=1)
    misfit = ((ratio * inv_var[:, None] - 1.0) ** 2).sum(axis=1)
    best = int(np.argmin(misfit))
    var_of_mean = _mean_variance_factor(rho[best, 0], float(n)) / n
    return min(float(np.sqrt(var_of_mean / inv_var[best])), MAX_EXTRAPOLATION * float(errs.max()))


def block_estimate(series: np.ndarray, extrapolate: bool = True) -> Estimate:
    """Mean of a time series with its blocking standard error; ``extrapolate=False`` gives
    the plateau rule alone (the estimate of shearjam 0.1, low for short series)."""
    x = np.asarray(series, float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        return Estimate(float("nan"), float("nan"), 0.0, False)
    mean = float(np.mean(x))
    if x.size < 2 or np.ptp(x) == 0.0:
        return Estimate(mean, 0.0, float(x.size), x.size >= 2)
    errs, blocks = blocking_levels(x)
    usable = blocks >= MIN_BLOCKS
    if not usable.any():
        return Estimate(mean, float(errs.max()), 1.0, False)
    errs, blocks = errs[usable], blocks[usable]
    sigma = errs / np.sqrt(2.0 * (blocks - 1))  # uncertainty of each error estimate
    chosen = len(errs) - 1
    converged = False
    for level in range(len(errs) - 1):
        if np.all(errs[level + 1 :] <= errs[level] + 2.0 * sigma[level]):
            chosen, converged = level, True
            break
    err = float(errs[chosen])
    if extrapolate:
        err = max(err, _extrapolated_error(errs, blocks, x.size))
    var = float(np.var(x, ddof=1))
    n_eff = var / err**2 if err > 0 else float(x.size)
    return Estimate(mean, err, float(min(n_eff, x.size)), converged)


def ratio_estimate(num: np.ndarray, den: np.ndarray, factor: float = 1.0,
                   extrapolate: bool = True) -> Estimate:
    """factor * <num> / <den>, with the error of the linearised series num/<num> - den/<den>
    (``extrapolate`` as in ``block_estimate``)."""
    a = block_estimate(num, extrapolate)
    b = block_estimate(den, extrapolate)
    if a.mean == 0.0 or b.mean == 0.0 or not np.isfinite(a.mean * b.mean):
        return Estimate(float("nan"), float("nan"), 0.0, False)
    value = factor * a.mean / b.mean
    z = np.asarray(num, float) / a.mean - np.asarray(den, float) / b.mean
    rel = block_estimate(z, extrapolate)
    return Estimate(value, abs(value) * rel.err, rel.n_eff, rel.converged)


def halves_z(series: np.ndarray) -> float:
    """Stationarity check: (mean of the second half - mean of the first half) of a series
    over their combined blocking errors. |z| of a few or more says the series drifts (a
    transient not yet over, or a switch between states) beyond what its own errors allow;
    nan for fewer than 2 * MIN_BLOCKS samples or a constant series."""
    x = np.asarray(series, float)
    if x.size < 2 * MIN_BLOCKS:
        return float("nan")
    half = x.size // 2
    a, b = block_estimate(x[:half]), block_estimate(x[half:2 * half])
    err = float(np.hypot(a.err, b.err))
    return (b.mean - a.mean) / err if err > 0 else float("nan")
