"""First-run cost: the compilation of the engine's kernels, and their load from numba's cache.

    python benchmarks/bench_compile.py [--cases 2-linear-inertial 3-linear-inertial ...]

The kernels are compiled per dimension, contact law and dynamics, on the first run of each
combination, and cached on disk (``$XDG_CACHE_HOME/shearjam/numba``); a later process loads
them. For each case this runs one tiny point (N = 64, 128 in 4D) twice, each in a fresh process that
shares a fresh, empty cache directory: the first compiles, the second loads. It prints the
wall and CPU seconds of each (CPU time is the better figure on a shared machine: it does not
count the time the process waits for a core) and the share of the first run that is
compilation. A case is D-LAW-DYNAMICS, with LAW ``linear``, ``hertz`` or ``frictional``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile

import numba

PHI = {2: 0.70, 3: 0.50, 4: 0.35}  # unjammed: the few steps of a tiny run are all the same
N = {2: 64, 3: 64, 4: 128}  # (in 4D, 64 particles make a box narrower than the Verlet cutoff)
LAWS = {"linear": {}, "hertz": {"delta": 1.5}, "frictional": {"contact_law": "frictional",
                                                                "mu": 0.5}}
DEFAULT_CASES = ["2-linear-inertial", "3-linear-inertial", "4-linear-inertial",
                 "2-hertz-inertial", "2-linear-overdamped", "2-frictional-inertial"]

#: run in the child process: one tiny point, then its own wall and CPU time as JSON
CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from shearjam.config import RunConfig
from shearjam.md.engine import initial_state, run_state
cfg = RunConfig(**json.loads(sys.argv[1]))
state = initial_state(cfg)
run_state(state)
use = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": use.ru_utime + use.ru_stime}))
"""


def case_config(case: str) -> dict:
    """RunConfig keywords of a case D-LAW-DYNAMICS."""
    dim, law, dynamics = case.split("-")
    d = int(dim)
    cfg = {"dim": d, "n": N[d], "phi": PHI[d], "rate": 1e-2, "equil_strain": 0.01,
           "strain": 0.02, "dynamics": dynamics, **LAWS[law]}
    if dynamics == "overdamped":
        cfg["eta"] = 0.0
    return cfg


def run_child(config: dict, cache: str) -> dict:
    env = dict(os.environ, XDG_CACHE_HOME=cache, NUMBA_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(config)], env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the run {config} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=DEFAULT_CASES)
    args = parser.parse_args()
    print(f"# numba {numba.__version__}, {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}")
    print(f"{'case':>24} {'compile+run wall':>17} {'cpu':>7} {'cached wall':>12} {'cpu':>7}"
          f" {'compile share':>14}")
    for case in args.cases:
        config = case_config(case)
        with tempfile.TemporaryDirectory(prefix="shearjam-bench-compile-") as cache:
            first, second = run_child(config, cache), run_child(config, cache)
        share = 1.0 - second["cpu_s"] / first["cpu_s"]
        print(f"{case:>24} {first['wall_s']:>16.1f}s {first['cpu_s']:>6.1f}s "
              f"{second['wall_s']:>11.1f}s {second['cpu_s']:>6.1f}s {share:>13.0%}")


if __name__ == "__main__":
    main()
