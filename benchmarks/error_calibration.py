"""Are the blocking errors honest? <(mean / err)^2> over series of true mean 0, by length.

    python benchmarks/error_calibration.py [--n 20000] [--series 300] [--seed 1]

For stationary processes whose error of the mean is known, this draws ``--series`` series of
``--n`` samples and reports <(mean / err)^2> (1 for honest errors; above 1, errors too small
by its square root) with the plateau rule alone (``extrapolate=False``, the estimate of
shearjam 0.1) and with the current estimator, for:

- AR(1) series of exponential correlation time tau (the form the extrapolation fits);
- a sum of two AR(1) series of times tau / 20 and tau (not of that form).

The columns n/tau_int give the window's length in integrated correlation times. A typical
measured window of the validation campaign has n_eff of 30-160.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.signal import lfilter

from shearjam.md.stats import block_estimate

TAUS = (10.0, 50.0, 200.0, 400.0, 800.0)


def ar1(n: int, tau: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary AR(1) series of unit variance and exponential correlation time tau."""
    rho = np.exp(-1.0 / tau)
    e = rng.standard_normal(n) * np.sqrt(1.0 - rho * rho)
    e[0] = rng.standard_normal()
    return lfilter([1.0], [1.0, -rho], e)


def tau_int(tau: float) -> float:
    rho = np.exp(-1.0 / tau)
    return (1.0 + rho) / (1.0 - rho)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="samples per series")
    parser.add_argument("--series", type=int, default=300, help="series per case")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"<(mean/err)^2> over {args.series} series of {args.n} samples "
          f"(1 +- {np.sqrt(2.0 / args.series):.2f} for honest errors)")
    print(f"{'process':>10s} {'tau':>6s} {'n/tau_int':>10s} {'plateau rule':>13s} {'current':>8s}")
    for process in ("AR(1)", "two times"):
        for tau in TAUS:
            z2 = {False: [], True: []}
            for _ in range(args.series):
                if process == "AR(1)":
                    x = ar1(args.n, tau, rng)
                    length = args.n / tau_int(tau)
                else:
                    x = (ar1(args.n, tau / 20, rng) + ar1(args.n, tau, rng)) / np.sqrt(2.0)
                    length = args.n / (0.5 * (tau_int(tau / 20) + tau_int(tau)))
                for extrapolate in (False, True):
                    err = block_estimate(x, extrapolate=extrapolate).err
                    z2[extrapolate].append(x.mean() ** 2 / err**2)
            print(f"{process:>10s} {tau:6.0f} {length:10.0f} {np.mean(z2[False]):13.2f} "
                  f"{np.mean(z2[True]):8.2f}")


if __name__ == "__main__":
    main()
