"""Frictional flow curves: the local flow exponent and a jamming-point estimate from it
(docs/model.md, "Friction").

At fixed phi the flow exponent n(phi, gammadot) = d ln S / d ln gammadot tells the regimes
apart: n = 2 in the Bagnold regime below jamming, n -> 0 for a yield stress above it, and at
phi_J the critical n = y_gamma (2/5 for linear springs by the paper's exponents, which may not
hold with friction). ``jamming_from_flow_exponent`` takes, for each pair of neighbouring rates,
the phi at which n crosses a chosen value by linear interpolation in phi: a finite-rate
estimate that approaches phi_J as the rates go down (from above: at finite rates the critical
regime widens).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from shearjam.analysis.theory import table_friction
from shearjam.errors import ConfigError


def flow_exponents(df: pd.DataFrame, dim: int) -> pd.DataFrame:
    """n = d ln S / d ln gammadot between neighbouring rates at each phi of one dimension
    (one contact law: ``table_friction``), seeds averaged. Columns phi, rate_lo, rate_hi,
    rate (their geometric mean), n."""
    table_friction(df)
    sub = df[(df["dim"] == dim) & (df["S"] > 0)]
    mean = sub.groupby(["phi", "rate"], as_index=False)["S"].mean()
    rows = []
    for phi, group in mean.groupby("phi"):
        g = group.sort_values("rate")
        rates, stress = g["rate"].to_numpy(float), g["S"].to_numpy(float)
        for a in range(len(rates) - 1):
            n = np.log(stress[a + 1] / stress[a]) / np.log(rates[a + 1] / rates[a])
            rows.append({"phi": float(phi), "rate_lo": rates[a], "rate_hi": rates[a + 1],
                         "rate": float(np.sqrt(rates[a] * rates[a + 1])), "n": float(n)})
    return pd.DataFrame(rows, columns=["phi", "rate_lo", "rate_hi", "rate", "n"])


def jamming_from_flow_exponent(df: pd.DataFrame, dim: int, crossing: float = 0.4
                               ) -> pd.DataFrame:
    """For each pair of neighbouring rates, the lowest phi at which the flow exponent falls
    through ``crossing`` (in (0, 2)), interpolated linearly between the two volume fractions
    around it; NaN where it does not cross in the table's range. Columns rate, phi_J and
    resolution, half the phi step it was interpolated in (where in that step the exponent
    crosses is only as good as the linear interpolation: the grid sets the precision)."""
    if not 0.0 < crossing < 2.0:
        raise ConfigError(f"crossing must be in (0, 2), got {crossing!r}")
    expo = flow_exponents(df, dim)
    rows = []
    for rate, group in expo.groupby("rate"):
        g = group.sort_values("phi")
        phi, n = g["phi"].to_numpy(float), g["n"].to_numpy(float)
        below = np.flatnonzero((n[:-1] > crossing) & (n[1:] <= crossing))
        if below.size:
            k = below[0]
            est = phi[k] + (phi[k + 1] - phi[k]) * (n[k] - crossing) / (n[k] - n[k + 1])
            resolution = 0.5 * (phi[k + 1] - phi[k])
        else:
            est = resolution = float("nan")
        rows.append({"rate": float(rate), "phi_J": float(est), "resolution": float(resolution)})
    return pd.DataFrame(rows, columns=["rate", "phi_J", "resolution"])
