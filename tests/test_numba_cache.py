"""Compiled kernels are cached per version of all kernel sources (no stale cross-file cache)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from shearjam import _numba_cache


@pytest.mark.skipif(_numba_cache.user_cache_dir() is not None,
                    reason="the user's NUMBA_CACHE_DIR wins")
def test_cache_dir_follows_kernel_sources(tmp_path):
    code = ("import shearjam, numba; from shearjam import _numba_cache as c; "
            "print(numba.config.CACHE_DIR); print(c.kernel_hash())")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out[0] == str(tmp_path / "shearjam" / "numba" / out[1])
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out[0] == str(tmp_path / "mine")


SAVER = """
import sys, time
from numba.core.caching import IndexDataCacheFile
from shearjam._numba_cache import lock_cache_files
assert lock_cache_files()
cache, who, start, n = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
entries = IndexDataCacheFile(cache, "kernel", ("source stamp", 1))
while time.time() < start:
    pass
for i in range(n):
    entries.save(("signature", who, i), ("machine code", who, i))
"""


def test_processes_saving_at_once_keep_each_signature_its_own_code(tmp_path):
    """Four processes save 100 entries each into one function's cache at the same moment
    (numba's own save: index, first free data file, data). Unlocked, this loses entries and
    gives signatures the data of others (about 90 of the 400 on the 2-core dev machine);
    with lock_cache_files every signature must load its own data."""
    import time

    from numba.core.caching import IndexDataCacheFile

    script = tmp_path / "saver.py"
    script.write_text(SAVER)
    cache = tmp_path / "cache"
    cache.mkdir()
    start = time.time() + 2.0  # all four are running by then
    procs = [subprocess.Popen([sys.executable, str(script), str(cache), str(who), str(start),
                               "100"]) for who in range(4)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0, 0]
    entries = IndexDataCacheFile(str(cache), "kernel", ("source stamp", 1))
    loaded = {(who, i): entries.load(("signature", who, i)) for who in range(4)
              for i in range(100)}
    assert {k: v for k, v in loaded.items() if v != ("machine code", *k)} == {}


def test_the_package_kernels_go_through_the_lock(tmp_path):
    """A cached kernel compiled after importing the engine takes the lock: its lock file
    appears beside numba's index in the cache directory."""
    module = tmp_path / "kern.py"
    module.write_text("import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n"
                      "    return 2 * x\n")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import shearjam.md, kern; "
            "assert kern.twice(3) == 6")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env, check=True)
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env, check=True)  # load
    names = sorted(p.name for p in (tmp_path / "cache").rglob("*"))
    assert any(n.endswith(".nbi.lock") for n in names) and any(n.endswith(".nbc")
                                                              for n in names)


TOY_KERNELS = """
import numba
import numpy as np


@numba.njit(cache=True, parallel=True)
def partial_sums(a, threads):
    out = np.zeros(threads)
    for t in numba.prange(threads):
        out[t] = a[t::threads].sum()
    return out


@numba.njit(cache=True)
def total(a, threads):
    return partial_sums(a, threads).sum()
"""


def test_a_cached_caller_of_a_parallel_kernel_runs_once_the_kernels_are_set_up(tmp_path):
    """The shape of ``integrator.advance`` calling ``forces.thread_forces``: a cached caller
    compiled in a process that loaded its parallel callee from the cache. Loaded alone by a
    fresh process, it segfaults in numba 0.68 (the entry lacks the threading layer's start);
    after ``kernels.compiled`` (which every engine run goes through) it must run."""
    import warnings

    (tmp_path / "toy.py").write_text(TOY_KERNELS)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run(code: str) -> subprocess.CompletedProcess:
        code = f"import sys; sys.path.insert(0, sys.argv[1]); import numpy as np; {code}"
        return subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                              capture_output=True, text=True, timeout=300)

    assert run("import toy; assert toy.partial_sums(np.ones(10), 2).sum() == 10").returncode == 0
    assert run("import toy; assert toy.total(np.ones(10), 2) == 10").returncode == 0
    bare = run("import toy; toy.total(np.ones(10), 2)")
    if bare.returncode == 0:
        warnings.warn("this numba loads a cached caller of a parallel kernel safely; "
                      "_numba_cache.start_threading_layer may no longer be needed", stacklevel=1)
    set_up = run("from shearjam.md import kernels; kernels.compiled(2); import toy; "
                 "assert toy.total(np.ones(10), 2) == 10")
    assert set_up.returncode == 0, set_up.stderr
