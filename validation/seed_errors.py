"""Are single-run errors honest? The scatter between independent packings, in their errors.

At the 15 state points of p01 with |Phi| <= 0.005 (rates 1e-3, 1e-4, 1e-5) there are three
runs from independent packings: seed 0 (p01) and seeds 1, 2 (p05). Their weighted scatter
about the weighted mean, chi^2 / dof pooled over the points (30 degrees of freedom), is 1 when
each run's error is its true standard error. This recomputes every run's error from its
stored time series, with the plateau rule alone (the error estimate of engine 0.1) and with
the current estimator (plateau rule and extrapolation, `shearjam.md.stats`), and writes

    validation/results/calibration/seed-errors.csv    (observable, rate, estimator, chi2, dof)

Needs the stores (`validation/stores/`, not in git) and the current package:

    .venv/bin/python validation/seed_errors.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from shearjam.md import stats

HERE = Path(__file__).resolve().parent
STORES = [HERE / "stores" / f"v01-{stem}.store"
          for stem in ("p01-2d-lin-N1000-fast", "p05-2d-lin-N1000-seeds-fast")]
OUT = HERE / "results" / "calibration" / "seed-errors.csv"
PHI_J, MAX_DISTANCE, RATES = 0.84285, 0.005, (1e-3, 1e-4, 1e-5)
OBSERVABLES = ("T", "S", "P", "Z", "omega")


def run_errors(point: Path, summary: dict, extrapolate: bool) -> dict:
    """Means and errors of one stored run, recomputed from its time series."""
    with h5py.File(point / "timeseries.h5", "r") as h5:
        steady = ~h5["transient"][:].astype(bool)
        ts = {key: h5[key][:][steady] for key in ("T", "S", "P", "Z")}
    est = {key: stats.block_estimate(ts[key], extrapolate) for key in ts}
    # omega is a ratio of means, with the error of the linearised series
    est["omega"] = stats.ratio_estimate(ts["S"], ts["T"],
                                        summary["rate"] / summary["number_density"],
                                        extrapolate)
    return {"mean": {k: e.mean for k, e in est.items()},
            "err": {k: e.err for k, e in est.items()}}


def main() -> int:
    missing = [str(s) for s in STORES if not s.is_dir()]
    if missing:
        print("missing stores: " + ", ".join(missing), file=sys.stderr)
        return 1
    estimators = {"plateau rule (0.1)": False, "current": True}
    rows = []
    for label, extrapolate in estimators.items():
        groups: dict[tuple[float, float], list[dict]] = {}
        for store in STORES:
            for point in sorted((store / "points").iterdir()):
                if not (point / "timeseries.h5").is_file():
                    continue
                summary = json.loads((point / "summary.json").read_text())
                near = abs(summary["phi"] - PHI_J) <= MAX_DISTANCE + 1e-9
                if not near or summary["rate"] not in RATES:
                    continue
                groups.setdefault((round(summary["phi"], 5), summary["rate"]), []).append(
                    run_errors(point, summary, extrapolate))
        for rate in RATES:
            for key in OBSERVABLES:
                chi2 = dof = 0.0
                for (_, r), runs in groups.items():
                    if r != rate or len(runs) < 2:
                        continue
                    m = np.array([run["mean"][key] for run in runs])
                    w = 1.0 / np.array([run["err"][key] for run in runs]) ** 2
                    chi2 += float((w * (m - (w * m).sum() / w.sum()) ** 2).sum())
                    dof += len(runs) - 1
                rows.append({"observable": key, "rate": rate, "estimator": label,
                             "chi2": chi2, "dof": int(dof)})
    table = pd.DataFrame(rows)
    pooled = (table.groupby(["estimator", "observable"], sort=False)[["chi2", "dof"]].sum()
              .assign(chi2_per_dof=lambda t: t.chi2 / t.dof)["chi2_per_dof"].unstack())
    print(pooled[list(OBSERVABLES)].round(2).to_string())
    OUT.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT, index=False)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
