"""Steady-state means with standard errors that account for time correlation.

Blocking analysis (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)): consecutive pairs of
samples are averaged repeatedly; the naive standard error of the blocked series grows until the
blocks are longer than the correlation time, then stays on a plateau. The error reported is the
one at the first level from which no later level exceeds it by more than its own uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: fewest blocks a level may have to count as an error estimate
MIN_BLOCKS = 16


@dataclass(frozen=True)
class Estimate:
    """Mean, standard error, effective number of independent samples, and whether the
    blocking curve reached a plateau (False: the error is a lower bound; measure longer)."""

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


def block_estimate(series: np.ndarray) -> Estimate:
    """Mean of a time series with its blocking standard error."""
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
    var = float(np.var(x, ddof=1))
    n_eff = var / err**2 if err > 0 else float(x.size)
    return Estimate(mean, err, float(min(n_eff, x.size)), converged)


def ratio_estimate(num: np.ndarray, den: np.ndarray, factor: float = 1.0) -> Estimate:
    """factor * <num> / <den>, with the error of the linearised series num/<num> - den/<den>."""
    a = block_estimate(num)
    b = block_estimate(den)
    if a.mean == 0.0 or b.mean == 0.0 or not np.isfinite(a.mean * b.mean):
        return Estimate(float("nan"), float("nan"), 0.0, False)
    value = factor * a.mean / b.mean
    z = np.asarray(num, float) / a.mean - np.asarray(den, float) / b.mean
    rel = block_estimate(z)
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
