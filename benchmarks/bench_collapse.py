"""Collapse-fit speed: the Houdayer-Hartmann objective, one Nelder-Mead minimisation, and a
bootstrapped ``fit_collapse``, on a 2D data set of the committed validation tables.

    python benchmarks/bench_collapse.py [--results validation/results] [--quantity S]
                                        [--bootstrap 20] [--repeat 5]

The data set is the paper's model in 2D (inertial, Delta = 1, the paper's mixture) in the
paper's rate window, the report's largest collapse fit. The objective is timed at the paper's
exponents (mean of many calls, best of ``--repeat`` blocks), a minimisation from the paper's
exponents with phi_J and the exponents free, and the whole fit with ``--bootstrap`` replicas
(each replica minimises again from starts in every phi_J gap). Compilation is excluded
(one untimed call first). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

from shearjam.analysis import collapse
from shearjam.analysis.report import PAPER_WINDOW, _window, load_results, split_datasets


def paper_2d(results: str):
    """The rows of the paper's 2D model in the paper's rate window."""
    ds = next(d for d in split_datasets(load_results(results))
              if d.paper_model and d.dim == 2 and d.delta == 1.0)
    return _window(ds.rows, 2)


def best_of(repeat: int, fn, *args) -> float:
    """The shortest of ``repeat`` timings of fn(*args) [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="validation/results")
    ap.add_argument("--quantity", default="S", choices=collapse.QUANTITIES)
    ap.add_argument("--bootstrap", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rows = paper_2d(args.results)
    q = args.quantity
    curves = collapse._load_curves(rows, [q], 2, 1e-3)
    theory = collapse._theory(2, rows)
    free = ["phi_J", "alpha", collapse.PHI_EXPONENT[q]]
    interval = (theory["phi_J"] - 0.003, theory["phi_J"] + 0.003)
    objective = collapse._Objective(curves, free, {}, interval)
    v = objective.to_vector(theory)

    calls = 2000

    def evaluate() -> None:
        for _ in range(calls):
            objective(v)

    evaluate()
    per_call = best_of(args.repeat, evaluate) / calls
    objective.minimize([theory])
    per_min = best_of(args.repeat, objective.minimize, [theory])
    collapse.fit_collapse(rows, q, 2, n_bootstrap=2)
    fit_s = best_of(1, lambda: collapse.fit_collapse(rows, q, 2, n_bootstrap=args.bootstrap))
    print(json.dumps({
        "data": f"2D paper model, rates {PAPER_WINDOW[2]}", "quantity": q,
        "points": int(curves[0][1].n_points), "curves": int(len(curves[0][1].curve_phi)),
        "objective_us": round(per_call * 1e6, 2), "minimisation_ms": round(per_min * 1e3, 3),
        "bootstrap": args.bootstrap, "fit_collapse_s": round(fit_s, 2),
        "machine": platform.processor() or platform.machine(),
    }))


if __name__ == "__main__":
    main()
