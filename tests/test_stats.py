"""The error estimates (``md.stats``) against the analytic errors of known random processes.

An AR(1) series x_t = rho x_{t-1} + sqrt(1 - rho^2) e_t has unit variance and integrated
autocorrelation time (1 + rho) / (1 - rho): the standard error of its mean over n samples is
sqrt((1 + rho) / ((1 - rho) n)).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from shearjam.md.stats import MIN_BLOCKS, block_estimate, halves_z, ratio_estimate


def ar1(n: int, rho: float, rng: np.random.Generator) -> np.ndarray:
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    c = np.sqrt(1.0 - rho * rho)
    for t in range(1, n):
        x[t] = rho * x[t - 1] + c * e[t]
    return x


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9, 0.98])
def test_blocking_error_matches_the_ar1_error(rho):
    n = 2**16
    exact = np.sqrt((1 + rho) / ((1 - rho) * n))
    rng = np.random.default_rng(7)
    errs, n_eff = [], []
    for _ in range(8):
        est = block_estimate(ar1(n, rho, rng))
        assert est.converged
        errs.append(est.err)
        n_eff.append(est.n_eff)
    # each estimate within 35 %, their mean within 15 % of the analytic error (blocking
    # errs low by 5-15 % on average once the correlation time nears 1 % of the series)
    assert np.all(np.abs(np.array(errs) / exact - 1) < 0.35), np.array(errs) / exact
    assert np.mean(errs) / exact == pytest.approx(1.0, abs=0.15)
    assert np.mean(n_eff) == pytest.approx(n * (1 - rho) / (1 + rho), rel=0.4)


def ar1_fast(n: int, tau: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary AR(1) series of unit variance and exponential correlation time tau."""
    rho = np.exp(-1.0 / tau)
    e = rng.standard_normal(n) * np.sqrt(1.0 - rho * rho)
    e[0] = rng.standard_normal()
    return lfilter([1.0], [1.0, -rho], e)


@pytest.mark.parametrize("two_times", [False, True])
def test_errors_are_calibrated_at_fifty_correlation_times(two_times):
    # The length of a typical measured window: n / tau_int = 50. Over 300 series of true mean
    # 0, <(mean / err)^2> is 1 for honest errors. The plateau rule alone gives 1.6 (one
    # time) and 1.5 (two times, 10 and 200 samples); the extrapolation must do better. The
    # two-time process is not of the fitted form, so it tests how the fit degrades.
    n, tau = 20000, 200.0
    rng = np.random.default_rng(21)
    z2 = []
    for _ in range(300):
        if two_times:
            x = (ar1_fast(n, tau / 20, rng) + ar1_fast(n, tau, rng)) / np.sqrt(2.0)
        else:
            x = ar1_fast(n, tau, rng)
        z2.append(x.mean() ** 2 / block_estimate(x).err ** 2)
    # <z^2> of 300 unit normals: 1 +- 0.08
    assert 0.8 < np.mean(z2) < 1.25, np.mean(z2)


def test_a_series_shorter_than_its_correlation_is_flagged():
    est = block_estimate(ar1(4000, 0.999, np.random.default_rng(3)))
    exact = np.sqrt(1999.0 / 4000)  # (1 + rho) / (1 - rho) = 1999
    assert not est.converged
    assert est.err < exact  # a lower bound, as the flag says: extrapolation is capped


def test_degenerate_series():
    assert block_estimate(np.array([])).n_eff == 0.0
    assert not block_estimate(np.array([1.0, np.nan])).converged
    const = block_estimate(np.full(100, 2.5))
    assert (const.mean, const.err) == (2.5, 0.0)


def test_ratio_error_is_the_linearised_one():
    # <a>/<b> with independent white noise: relative error sqrt(ra^2 + rb^2) / sqrt(n)
    rng = np.random.default_rng(5)
    n, ra, rb = 2**15, 0.1, 0.2
    a = 3.0 * (1 + ra * rng.standard_normal(n))
    b = 2.0 * (1 + rb * rng.standard_normal(n))
    est = ratio_estimate(a, b, factor=4.0)
    assert est.mean == pytest.approx(6.0, rel=5e-3)
    assert est.err / est.mean == pytest.approx(np.hypot(ra, rb) / np.sqrt(n), rel=0.15)


def test_halves_z_is_a_unit_normal_for_a_stationary_series_and_large_for_a_drift():
    rng = np.random.default_rng(11)
    zs = np.array([halves_z(ar1(2**13, 0.9, rng)) for _ in range(60)])
    assert abs(zs.mean()) < 0.5 and 0.7 < zs.std() < 1.4
    # a drift of 2 standard deviations over the series: 1 between the halves' means
    drifting = ar1(2**13, 0.9, rng) + np.linspace(0.0, 2.0, 2**13)
    assert halves_z(drifting) > 5
    assert np.isnan(halves_z(np.ones(2 * MIN_BLOCKS - 1)))


@pytest.mark.parametrize("dynamics", ["inertial", "drag"])
def test_stored_time_series_give_back_the_summary(tmp_path, dynamics):
    # the re-estimation of stored runs (validation/reestimate.py) reads timeseries.h5 back
    # and must reproduce every statistical field the engine wrote from its own arrays
    from shearjam.config import RunConfig
    from shearjam.md.engine import simulate
    from shearjam.md.result import estimate_fields, read_timeseries

    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, equil_strain=0.05, strain=0.2,
                    dynamics=dynamics, exclude_rattlers=True)
    result = simulate(cfg)
    result.save(tmp_path)
    s = result.summary
    fields = estimate_fields(read_timeseries(tmp_path / "timeseries.h5"), s["rate"],
                             s["number_density"], rattler_free=True)
    assert ("bath_dissipation" in fields) == (dynamics == "drag")
    assert "Z_nr_err" in fields and fields["n_eff"].keys() == s["n_eff"].keys()
    for key, value in fields.items():
        np.testing.assert_equal(value, s[key], err_msg=key)


def test_the_summary_calls_the_viscosity_viscosity():
    """S / rate is "viscosity"; "mu" is the friction coefficient only (issue 35)."""
    from shearjam.md.result import estimate_fields

    rng = np.random.default_rng(3)
    n = 4000
    ts = {key: 1.0 + 0.1 * rng.standard_normal(n) for key in ("T", "S", "P", "Z", "power")}
    ts["dissipation"] = ts["power"].copy()
    ts["transient"] = np.zeros(n, bool)
    fields = estimate_fields(ts, rate=1e-2, number_density=1.0)
    assert "mu" not in fields and "mu_err" not in fields
    assert fields["viscosity"] == pytest.approx(100.0 * ts["S"].mean())
    assert fields["viscosity_err"] == pytest.approx(100.0 * fields["S_err"])
